"""Stage collect-demos: the scripted expert's demonstrations (cbtools.lfd.demos.expert) in the
simulated cell -> /demos/<name>/ee_pose (PoseStamped) and the scenes (record cbtools.scene).
Topic names live in `cbtools.lfd.names`.
"""

from __future__ import annotations

import json

import numpy as np

from cbtools.lfd import checks as K
from cbtools.lfd import names as N
from cbtools.lfd.demos.config import CollectConfig
from cbtools.lfd.demos.logio import pose_msg
from cbtools.sim import ceiling as C
from cbtools.stage import StageContext, stage


@stage("collect-demos", config=CollectConfig, version="1", inputs="none")
def collect_stage(ctx: StageContext, cfg: CollectConfig) -> dict:
    from cbtools.lfd.demos.expert import ExpertStyle, expert_demo, nominal_start

    style = ExpertStyle(pos_noise_m=cfg.pos_noise_mm / 1000, rot_noise_deg=cfg.rot_noise_deg,
                        samples=(cfg.samples_min, cfg.samples_max), rot_drift_deg=C.ROT_DRIFT_DEG[cfg.cell])
    start = K.start_point(cfg.start) if cfg.start else None
    rng = np.random.default_rng(ctx.seed if ctx.seed is not None else 0)
    demos, t0 = [], 0
    jobs = [(target, k) for target in K.parse_cells(cfg.targets) for k in range(cfg.per_target)]
    for target, k in ctx.progress(jobs, description="demonstrations", unit="demo"):
        cell = K.scene(target, cfg.ducts, cfg.cell)
        s = start if start is not None else nominal_start(cell) + rng.normal(0.0, style.start_spread_m, 3)
        name = f"cell{target[0]}_{target[1]}_{k}".replace("-", "m")
        d = expert_demo(cell, s, rng, style, name=name, t0_ns=t0)
        demos.append(d)
        t0 = int(d.t_ns[-1]) + 5_000_000_000
    with ctx.writer() as w:
        for d in ctx.progress(demos, description="writing demonstrations"):
            topic = N.DEMO_TOPIC.format(name=d.name)
            for tn, p in zip(d.t_ns, d.poses):
                w.write(topic, N.POSE_TYPE, pose_msg(tn, p), log_time_ns=int(tn))
        w.metadata(N.SCENE_RECORD, {d.name: json.dumps(K.scene(d.target, cfg.ducts, cfg.cell).to_dict())
                                    for d in demos})
    counts = [len(d.t_ns) for d in demos]
    return {"demos": len(demos), "samples": f"{min(counts)}-{max(counts)}"}
