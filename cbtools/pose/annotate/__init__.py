"""Keypoint annotation from the ground truth (§2.5, the files of Appendix A): the stage annotate
projects the keypoints of a collected log, decides their visibility from the rendered labels and
depth, adds bbox, objpos and scale (annotate.py), splits runs into training and validation, and
writes Keypoints2D/3D with the MPII/H36M annotation files (logio.py)."""
