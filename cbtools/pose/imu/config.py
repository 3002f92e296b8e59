"""The config of imu-pose (issue 12, §2.4.3); light: no numpy/torch at import."""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.errors import BadInput
from cbtools.params import param

MACHINES = ("", "excavator", "kuka-bucket")
"""--machine values: '' = the log's own, else cbtools.sim.excavator.MACHINES."""


@dataclass(frozen=True)
class ImuPoseConfig:
    machine: str = param("", help="Rig whose URDF gives the link lengths; '' = the log's "
                              "(/camera/segmentation/labels machine).")
    max_gap: float = param(1.5, min=1.0, max=100.0,
                           help="Widest spacing of two IMU samples interpolated between (slerp), "
                                "in IMU periods (the median sample spacing); a wider gap is "
                                "missing data: an image in it takes a sample only within half a "
                                "period, else its IMU keypoints are NaN (score 0).")

    def __post_init__(self) -> None:
        if self.machine not in MACHINES:
            raise BadInput(f"--machine '{self.machine}' is unknown; known machines: "
                           f"{', '.join(m for m in MACHINES if m)} (or '' for the log's own)")
