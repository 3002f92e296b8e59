"""Stage gc: thin adapter between aligned demonstrations and the generalized cylinder
(cbtools.lfd.gc.gc): `/aligned/*/ee_pose` -> `/gc/cylinder` (GeneralizedCylinder).
"""

from __future__ import annotations

import numpy as np

from cbtools.errors import BadInput
from cbtools.lfd.demos.logio import load_demos
from cbtools.lfd.gc import logio as G
from cbtools.lfd.gc.config import GCConfig
from cbtools.stage import StageContext, stage


@stage("gc", config=GCConfig, version="1")
def gc_stage(ctx: StageContext, cfg: GCConfig) -> dict:
    from cbtools.lfd.gc.gc import build_gc

    d = load_demos(ctx.inputs, cfg.topic, "aligned demonstration", unaligned=True)
    counts = {len(p) for p in d.poses}
    if len(counts) > 1 or any(not np.array_equal(t, d.times[0]) for t in d.times):
        raise BadInput(f"{', '.join(d.sources)}: not aligned (sample counts "
                       f"{sorted(counts)} or log_times differ); run `cbtools align` first")
    try:
        params = cfg.gc_params()
        from cbtools.lfd.align.align import validate_demo
        for p, s in zip(d.poses, d.sources):
            validate_demo(p, s, 2)
        gc = build_gc(np.stack(d.poses), params)
    except ValueError as e:
        raise BadInput(str(e)) from None
    t = d.times[0]
    period = int(np.median(np.diff(t))) if len(t) > 1 else 0
    with ctx.writer() as w:
        w.write(G.GC_TOPIC, G.GC_TYPE, G.gc_to_msg(gc, d.frame_id, int(t[0]), period, d.names),
                log_time_ns=int(t[0]))
    return {"demos": len(d.names), "sections": gc.n, "insertion_index": gc.insertion_index,
            "critical": int(len(gc.critical_indices)),
            "min_area_cm2": float(gc.areas[gc.insertion_index] * 1e4)}
