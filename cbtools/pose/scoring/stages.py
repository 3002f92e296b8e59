"""The score-pose stage (issue 12): a thin adapter; heavy imports inside the function."""

from __future__ import annotations

from cbtools.errors import BadInput
from cbtools.pose.scoring.config import ScorePoseConfig
from cbtools.stage import StageContext, stage


@stage("score-pose", config=ScorePoseConfig, version="1")
def score_pose_stage(ctx: StageContext, cfg: ScorePoseConfig) -> dict:
    """Tables 2.3-2.6 and the occlusion-protocol figures; the log holds per-frame errors."""
    from cbtools.pose.scoring.logio import score_logs, write_errors
    from cbtools.pose.scoring.report import render

    if not ctx.inputs:
        raise BadInput("score-pose needs a truth log (then any estimate logs)")
    scored = score_logs(ctx.inputs[0], ctx.inputs[1:], cfg.split, cfg.alpha)
    with ctx.writer() as w:
        write_errors(w, scored)
    return {**scored.headline(), "report": render(scored.result)}
