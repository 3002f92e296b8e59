"""The annotate stage: a thin adapter; heavy imports inside the function."""

from __future__ import annotations

from cbtools.log import LogReader
from cbtools.pose.annotate.config import AnnotateConfig
from cbtools.pose.checks import one_input
from cbtools.stage import StageContext, stage


@stage("annotate", config=AnnotateConfig, version="1")
def annotate_stage(ctx: StageContext, cfg: AnnotateConfig) -> dict:
    """2D/3D keypoints with visibility, bbox, objpos, scale; MPII/H36M files attached."""
    from cbtools.pose.annotate.logio import annotate_log

    path = one_input(ctx, "collected log")
    seed = 0 if ctx.seed is None else ctx.seed
    with LogReader(path) as reader, ctx.writer() as w:
        return annotate_log(reader, w, cfg.val_fraction, seed, cfg.passthrough, ctx.progress)
