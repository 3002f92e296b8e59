"""The occlude stage: a thin adapter; heavy imports inside the function."""

from __future__ import annotations

from cbtools.log import LogReader
from cbtools.pose.checks import one_input
from cbtools.pose.occlude.config import OccludeConfig
from cbtools.stage import StageContext, stage


@stage("occlude", config=OccludeConfig, version="1")
def occlude_stage(ctx: StageContext, cfg: OccludeConfig) -> dict:
    """The §2.6.3 protocol: IMU missing at 4-6, bucket covered at 10-12, both at 13-16."""
    from cbtools.pose.occlude.logio import occlude_log

    path = one_input(ctx, "collected log")
    with LogReader(path) as reader, ctx.writer() as w:
        return occlude_log(reader, w, cfg.points, cfg.margin, ctx.progress)
