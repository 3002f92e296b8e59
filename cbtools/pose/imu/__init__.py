"""The sensor-based pose (§2.4.3): the stage imu-pose takes the four IMU orientations at each
image, fits the joint angles and runs the URDF forward kinematics, the base aligned to the truth
(kinematics.py), and writes /pose_imu/keypoints in the camera optical frame (logio.py)."""
