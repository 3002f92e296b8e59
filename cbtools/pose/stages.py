"""Pose-dataset stages: collect-excavator, annotate, occlude, import-images (thin adapters)."""

from __future__ import annotations

import time

from cbtools.errors import BadInput
from cbtools.log import LogReader
from cbtools.pose.config import AnnotateConfig, CollectConfig, ImportConfig, OccludeConfig
from cbtools.stage import StageContext, stage


def _one_input(ctx: StageContext, what: str):
    if len(ctx.inputs) != 1:
        raise BadInput(f"{ctx.spec.name} takes one {what}, got {len(ctx.inputs)}")
    return ctx.inputs[0]


@stage("collect-excavator", config=CollectConfig, version="1", inputs="none")
def collect_stage(ctx: StageContext, cfg: CollectConfig) -> dict:
    """Simulated collection rig (§2.5): images, camera info, TF, joint truth, IMUs."""
    from cbtools.pose.collect import imu_streams, joint_stream, plan_collection, render_runs
    from cbtools.pose.collect_log import StreamWriter, write_collection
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
                                description="collect-excavator")
        stats = write_collection(w, rig, plan, rendered, streams, cfg.image_format, cfg.poses())
    wall = time.perf_counter() - start
    dropped = sum(int((~s.valid).sum()) for s in imus.values())
    return {"frames": stats["frames"], "runs": stats["runs"], "imu": stats["imu"],
            "imu_dropped": dropped, "frames_per_s": round(stats["frames"] / wall, 1)}


@stage("annotate", config=AnnotateConfig, version="1")
def annotate_stage(ctx: StageContext, cfg: AnnotateConfig) -> dict:
    """2D/3D keypoints with visibility, bbox, objpos, scale; MPII/H36M files attached."""
    from cbtools.pose.annotate_log import annotate_log

    path = _one_input(ctx, "collected log")
    seed = 0 if ctx.seed is None else ctx.seed
    with LogReader(path) as reader, ctx.writer() as w:
        return annotate_log(reader, w, cfg.val_fraction, seed, cfg.passthrough, ctx.progress)


@stage("occlude", config=OccludeConfig, version="1")
def occlude_stage(ctx: StageContext, cfg: OccludeConfig) -> dict:
    """The §2.6.3 protocol: IMU missing at 4-6, bucket covered at 10-12, both at 13-16."""
    from cbtools.pose.occlude_log import occlude_log

    path = _one_input(ctx, "collected log")
    with LogReader(path) as reader, ctx.writer() as w:
        return occlude_log(reader, w, cfg.points, cfg.margin, ctx.progress)


@stage("import-images", config=ImportConfig, version="1", inputs="any")
def import_stage(ctx: StageContext, cfg: ImportConfig) -> dict:
    """A folder of annotated images (+ IMU CSV) -> the same log shape as a collection."""
    from cbtools.pose.importer import import_folder

    folder = _one_input(ctx, "image folder")
    with ctx.writer() as w:
        return import_folder(folder, w, cfg)


# The estimators (issue 12) register their stages on import.
from cbtools.pose import est2d_stages, imuscore_stages, lift_stages  # noqa: E402,F401
