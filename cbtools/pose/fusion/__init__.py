"""Fusion of the vision and IMU poses (§2.4.3): the stage train-fusion trains the lifting network
with its IMU branch (Fig 2.8, through cbtools.pose.lifting), and fuse fuses either with that
network (--method dnn) or with the EKF of Fig 2.9/2.10 (ekf.py, run per collection run by
fuse.py) into /pose_fused/keypoints."""
