"""The collect-excavator stage: a thin adapter; heavy imports inside the function."""

from __future__ import annotations

import time

from cbtools.errors import BadInput
from cbtools.pose.collect.config import CollectConfig
from cbtools.stage import StageContext, stage


@stage("collect-excavator", config=CollectConfig, version="1", inputs="none")
def collect_stage(ctx: StageContext, cfg: CollectConfig) -> dict:
    """Simulated collection rig (§2.5): images, camera info, TF, joint truth, IMUs."""
    from cbtools.pose.collect.collect import (
        imu_streams,
        joint_stream,
        plan_collection,
        render_runs,
    )
    from cbtools.pose.collect.logio import StreamWriter, write_collection
    from cbtools.sim.camera import Pinhole
    from cbtools.sim.excavator import make_rig

    if ctx.inputs:
        raise BadInput(f"collect-excavator takes no input logs, got {len(ctx.inputs)}")
    seed = 0 if ctx.seed is None else ctx.seed
    rig = make_rig(cfg.machine)
    cam = Pinhole(cfg.size, cfg.size, cfg.vfov)
    try:
        plan = plan_collection(rig, cam, cfg.frames, cfg.triggers, cfg.modes(), cfg.poses(),
                               cfg.randomize, cfg.repeat_task, seed)
    except RuntimeError as exc:
        raise BadInput(f"{exc}; try a wider --vfov or other --camera-modes") from None
    params = cfg.imu()
    start = time.perf_counter()
    imus = imu_streams(rig, plan, params, seed)
    joints = joint_stream(rig, plan, cfg.joint_rate)
    with ctx.writer() as w:
        streams = StreamWriter(w, rig, joints, imus, params)
        rendered = ctx.progress(render_runs(plan, cfg.workers), total=len(plan.runs),
                                description="collect-excavator", unit="run")
        stats = write_collection(w, rig, plan, rendered, streams, cfg.image_format, cfg.poses())
    wall = time.perf_counter() - start
    dropped = sum(int((~s.valid).sum()) for s in imus.values())
    return {"frames": stats["frames"], "runs": stats["runs"], "imu": stats["imu"],
            "imu_dropped": dropped, "frames_per_s": round(stats["frames"] / wall, 1)}
