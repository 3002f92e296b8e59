"""The train-3d and infer-3d stages (issue 12): thin adapters; heavy imports inside."""

from __future__ import annotations

import time

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose.lifting.config import Infer3DConfig, Train3DConfig
from cbtools.stage import StageContext, stage


@stage("train-3d", config=Train3DConfig, version="1")
def train3d_stage(ctx: StageContext, cfg: Train3DConfig) -> dict:
    """§2.4.2 lifting network trained on the training split (Eq 2.2, Adam + decay)."""
    from cbtools.pose.lifting.logio import train_and_write

    return train_and_write(ctx, cfg, fusion=False)


@stage("infer-3d", config=Infer3DConfig, version="1")
def infer3d_stage(ctx: StageContext, cfg: Infer3DConfig) -> dict:
    """One /pose3d/keypoints per /pose2d/keypoints, at its log time."""
    from cbtools.pose import constants as C
    from cbtools.pose.lifting import lift as L
    from cbtools.pose.lifting import logio

    if len(ctx.inputs) < 2:
        raise BadInput(f"infer-3d takes a train-3d model and an infer-2d output, got {len(ctx.inputs)} input(s)")
    net, stats, extra = logio.load_model(ctx, "pose3d", "infer-3d")
    j = logio.join(ctx.inputs[1:], [C.TOPIC_POSE_2D])
    est = j.need(C.TOPIC_POSE_2D, "infer-3d", "an infer-2d output")
    cams = logio.model_cams(extra, "infer-3d", j, est.t_ns)
    xy, score, few = logio.min_keypoints(est.xy, est.score, cfg.min_keypoints)
    start = time.perf_counter()
    xyz = L.predict(net, L.Samples(xy, score, cams), stats)
    wall = time.perf_counter() - start
    present = np.isfinite(xy).all(axis=2)
    xyz = np.where(present[..., None], xyz, np.nan)
    logio.write3d(ctx, C.TOPIC_POSE_3D, est.t_ns, xyz, np.where(present, score, 0.0), est.is_val, est.run, j)
    return {"frames": len(est), "frames_missing": int(few.sum()),
            "keypoints_missing": int((~present).sum()),
            "ms_per_frame": round(1000 * wall / max(len(est), 1), 4)}
