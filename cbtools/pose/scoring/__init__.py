"""Scoring pose estimates against the truth (§2.6): the stage score-pose computes Tables 2.3-2.6
and the numbers of the occlusion-protocol figures (Fig 2.21/2.22/2.25) (score.py, on
cbtools.pose.metrics), reads and writes the logs (logio.py) and prints the tables in the seed's
layout (report.py)."""
