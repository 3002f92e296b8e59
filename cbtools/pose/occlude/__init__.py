"""The occlusion evaluation protocol (§2.6.3): the stage occlude keeps 16 points per repeat,
drops the IMU data at points 4-6, covers the bucket at 10-12 and both at 13-16 (occlude.py, pure
functions), and writes the protocol log with one OcclusionEvent per point (logio.py)."""
