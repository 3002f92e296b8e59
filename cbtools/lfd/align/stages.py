"""Stage align: thin adapter between demonstration logs and the alignment core
(cbtools.lfd.align.align).

Topics: demos `/demos/<name>/ee_pose` -> `/aligned/<name>/ee_pose` (n messages each, message k
of every demo at one log_time).
"""

from __future__ import annotations

import numpy as np

from cbtools.errors import BadInput
from cbtools.lfd.align.config import AlignConfig
from cbtools.lfd.demos.logio import load_demos
from cbtools.lfd.gc import logio as G
from cbtools.stage import StageContext, stage


@stage("align", config=AlignConfig, version="1")
def align_stage(ctx: StageContext, cfg: AlignConfig) -> dict:
    from cbtools.lfd.align.align import align_demos

    d = load_demos(ctx.inputs, cfg.topic)
    try:
        res = align_demos(d.poses, cfg.epsilon, cfg.n, rot_scale=cfg.rot_scale, window=cfg.window,
                          smooth=cfg.smooth, names=d.sources)
    except ValueError as e:
        raise BadInput(str(e)) from None
    t_ref = d.times[res.reference]
    period = max(1, int(round((int(t_ref[-1]) - int(t_ref[0])) / (cfg.n - 1))))
    t = int(t_ref[0]) + period * np.arange(cfg.n, dtype=np.int64)
    with ctx.writer() as w:
        for k in range(cfg.n):  # time order: message k of every demo at one log_time
            for name, demo in zip(d.names, res.aligned):
                w.write(G.aligned_topic(name), G.POSE_TYPE, G.pose_msg(demo[k], d.frame_id, t[k]),
                        log_time_ns=int(t[k]))
    pos = np.stack([demo[:, :3] for demo in res.aligned])
    return {"demos": len(d.names), "n": cfg.n, "reference": d.names[res.reference],
            "key_points": int(sum(len(k) for k in res.keypoints)),
            # demos whose RDP key points were capped at n (the most significant kept)
            "key_points_capped": int((res.keypoints_dropped > 0).sum()),
            "key_points_dropped": int(res.keypoints_dropped.sum()),
            "tolerance_mm": round(float(res.tolerance.max()) * 1e3, 3),
            # how far apart the aligned demos are: largest distance of one from their mean
            "spread_mm": round(float(np.linalg.norm(pos - pos.mean(0), axis=-1).max()) * 1e3, 3)}
