"""The imu-pose and score-pose stages (issue 12): thin adapters; heavy imports inside the functions."""

from __future__ import annotations

from cbtools.errors import BadInput
from cbtools.pose.imuscore_config import ImuPoseConfig, ScorePoseConfig
from cbtools.stage import StageContext, stage


@stage("imu-pose", config=ImuPoseConfig, version="1")
def imu_pose_stage(ctx: StageContext, cfg: ImuPoseConfig) -> dict:
    """Sensor-based pose (§2.4.3): FK of the IMU orientations, base aligned to the truth."""
    from cbtools.log import LogReader
    from cbtools.pose.imu_pose import imu_pose

    if len(ctx.inputs) != 1:
        raise BadInput(f"imu-pose takes one log, got {len(ctx.inputs)}")
    with LogReader(ctx.inputs[0]) as reader:
        est = imu_pose(reader, cfg.machine, cfg.max_gap, ctx.progress)
    with ctx.writer() as w:
        est.write(w)
    return est.figures


@stage("score-pose", config=ScorePoseConfig, version="1")
def score_pose_stage(ctx: StageContext, cfg: ScorePoseConfig) -> dict:
    """Tables 2.3-2.6 and the occlusion-protocol figures; the log holds per-frame errors."""
    from cbtools.pose.score import render, score_logs, write_errors

    if not ctx.inputs:
        raise BadInput("score-pose needs a truth log (then any estimate logs)")
    scored = score_logs(ctx.inputs[0], ctx.inputs[1:], cfg.split, cfg.alpha)
    with ctx.writer() as w:
        write_errors(w, scored)
    return {**scored.headline(), "report": render(scored.result)}
