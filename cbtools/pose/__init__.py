"""Pose estimation of articulated construction machines (Chapter 2): the datasets, the
estimators and their scoring, one subpackage per method.

* ``collect``: collect-excavator, the simulated collection rig with its IMUs (§2.5);
* ``annotate``: annotate, keypoints, visibility and the Appendix A files (§2.5);
* ``occlude``: occlude, the occlusion protocol (§2.6.3);
* ``imports``: import-images, a user's own annotated images (+ IMU CSV);
* ``hourglass``: train-2d, infer-2d, the stacked hourglass (§2.4.1);
* ``lifting``: train-3d, infer-3d, the lifting network (§2.4.2);
* ``fusion``: train-fusion, fuse, the DNN and EKF fusion (§2.4.3);
* ``imu``: imu-pose, the sensor-based pose (§2.4.3);
* ``scoring``: score-pose, Tables 2.3-2.6 and the protocol figures (§2.6).

Shared by several methods: ``constants``, ``messages``, ``tftree``, ``checks``,
``estimates``, ``formats``, ``metrics``, ``train_core``, ``draw``. Every command is in
``commands.py``; each method's stages are in its ``stages.py``.
"""
