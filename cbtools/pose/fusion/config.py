"""Configs of train-fusion and fuse (issue 12, §2.4.3); light: no torch at import."""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.params import param
from cbtools.pose.lifting.config import TrainLift

METHODS = ("ekf", "dnn")


@dataclass(frozen=True)
class TrainFusionConfig(TrainLift):
    """train-fusion: the lifting network with the IMU branch (Fig 2.8)."""

    drop_p: float = param(0.1, min=0.0, max=1.0)
    """Chance a training 2D keypoint, and separately an IMU keypoint, is dropped (missing)."""
    corrupt_p: float = param(0.15, min=0.0, max=1.0)
    """Chance a training keypoint is displaced far with a low score (< 0.3): a covered bucket."""
    imu_drop_p: float = param(0.3, min=0.0, max=1.0)
    """Chance the whole IMU input of a training frame is masked, so the net learns both cases."""
    imu_skip: bool = True
    """Also add the IMU pose to the output where present, so the net learns a correction to it
    (--no-imu-skip: the IMU enters through the Fig 2.8 branch only)."""


@dataclass(frozen=True)
class FuseConfig:
    method: str = param("ekf", choices=METHODS)
    """ekf: filterpy EKF of /pose3d/keypoints (update) and /pose_imu/keypoints (predict);
    dnn: the train-fusion network on /pose2d/keypoints and /pose_imu/keypoints (needs --model)."""
    min_score: float = param(0.3, min=0.0, max=1.0)
    """ekf: a vision keypoint with a lower score counts as missing (a covered bucket)."""
    q: float = param(0.01, min=0.0, max=100.0)
    """ekf: IMU displacement noise, m/sqrt(s): Q = q^2 dt per frame. 0.01: about 0.5 degree
    of orientation error on a 1.2 m link per second (frames of the rigs are ~1.3 s apart)."""
    r: float = param(0.085, min=0.0, min_exclusive=True, max=100.0)
    """ekf: vision keypoint noise per axis, m (std). 0.085: the seed's lab 3D error, 144.65 mm
    (Table 2.5), over sqrt(3) axes; set it from train-3d's held_out_error_mm / sqrt(3)."""
    p0: float = param(4e-4, min=0.0, max=1e4)
    """ekf: variance of the first IMU sample of a run, m^2 (0 means r^2). 4e-4 (20 mm std): the
    IMU pose is accurate at the start of a trajectory (§2.4.3), its base aligned to the truth."""
    min_keypoints: int = param(2, min=1, max=4)
    """dnn: fewest 2D keypoints for a vision input; below it the frame's vision is missing."""
