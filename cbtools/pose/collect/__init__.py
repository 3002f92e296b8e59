"""Dataset collection in simulation (§2.5; the lab rig of §2.5.1): the stage collect-excavator
plans runs (one work cycle seen from one camera pose), renders them as shards (collect.py),
simulates the four IMUs with their noise, drift and dropouts (imu.py, checked by its Allan
deviation) and writes images, camera info, TF, encoder and IMU streams (logio.py)."""
