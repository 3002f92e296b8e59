"""The imu-pose stage (issue 12): a thin adapter; heavy imports inside the function."""

from __future__ import annotations

from cbtools.errors import BadInput
from cbtools.pose.imu.config import ImuPoseConfig
from cbtools.stage import StageContext, stage


@stage("imu-pose", config=ImuPoseConfig, version="1")
def imu_pose_stage(ctx: StageContext, cfg: ImuPoseConfig) -> dict:
    """Sensor-based pose (§2.4.3): FK of the IMU orientations, base aligned to the truth."""
    from cbtools.log import LogReader
    from cbtools.pose.imu.logio import imu_pose

    if len(ctx.inputs) != 1:
        raise BadInput(f"imu-pose takes one log, got {len(ctx.inputs)}")
    with LogReader(ctx.inputs[0]) as reader:
        est = imu_pose(reader, cfg.machine, cfg.max_gap, ctx.progress)
    with ctx.writer() as w:
        est.write(w)
    return est.figures
