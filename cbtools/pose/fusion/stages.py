"""The train-fusion and fuse stages (issue 12): thin adapters; heavy imports inside."""

from __future__ import annotations

import time

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose.fusion.config import FuseConfig, TrainFusionConfig
from cbtools.stage import StageContext, stage


@stage("train-fusion", config=TrainFusionConfig, version="1")
def train_fusion_stage(ctx: StageContext, cfg: TrainFusionConfig) -> dict:
    """Fig 2.8 DNN fusion: the lifting network with the IMU pose at the last residual."""
    from cbtools.pose.lifting.logio import train_and_write

    return train_and_write(ctx, cfg, fusion=True)


@stage("fuse", config=FuseConfig, version="1")
def fuse_stage(ctx: StageContext, cfg: FuseConfig) -> dict:
    """EKF (Fig 2.9/2.10) or DNN (Fig 2.8) fusion of the vision and IMU poses."""
    from cbtools.pose import constants as C
    from cbtools.pose.fusion import fuse as F
    from cbtools.pose.lifting import lift as L
    from cbtools.pose.lifting import logio

    who = f"fuse --method {cfg.method}"
    data = ctx.inputs[1:] if cfg.method == "dnn" else ctx.inputs
    if cfg.method == "ekf" and F.model_inputs(ctx.inputs):
        raise BadInput(f"{F.model_inputs(ctx.inputs)[0]}: a model log; fuse --method ekf takes no model")
    if not data:
        raise BadInput(f"{who} needs logs with the estimates, got none")
    if cfg.method == "dnn":
        net, stats, extra = logio.load_model(ctx, "fusion", who)
    vision_topic = C.TOPIC_POSE_2D if cfg.method == "dnn" else C.TOPIC_POSE_3D
    j = logio.join(data, [vision_topic, C.TOPIC_POSE_IMU, C.TOPIC_KEYPOINTS_2D])
    vis = j.need(vision_topic, who, "the infer-2d output" if cfg.method == "dnn" else "the infer-3d output")
    imu = j.need(C.TOPIC_POSE_IMU, who, "the imu-pose output")
    t = F.frame_times(vis, imu)
    is_val, run = F.split_of(t, j.get(C.TOPIC_KEYPOINTS_2D), vis, imu)
    v, i = vis.aligned(t), imu.aligned(t)
    if cfg.method == "ekf":
        import cbtools.pose.fusion.ekf  # noqa: F401  (filterpy's import is not fusion time)

        used = np.isfinite(v.xyz).all(axis=2) & (v.score >= cfg.min_score)
        vxyz = np.where(used[..., None], v.xyz, np.nan)
        start = time.perf_counter()
        xyz = F.ekf_fuse(t, run, i.xyz, vxyz, cfg.q, cfg.r, cfg.p0 or None)
        wall = time.perf_counter() - start
    else:
        cams = logio.model_cams(extra, who, j, t)
        xy, score, few = logio.min_keypoints(v.xy, v.score, cfg.min_keypoints)
        used = np.isfinite(xy).all(axis=2)
        start = time.perf_counter()
        xyz = L.predict(net, L.Samples(xy, score, cams, imu=i.xyz), stats)
        wall = time.perf_counter() - start
        nothing = few & ~np.isfinite(i.xyz).all(axis=2).any(axis=1)
        xyz[nothing] = np.nan
    score = F.fused_score(np.where(used, v.score, 0.0), i.xyz, xyz)
    logio.write3d(ctx, C.TOPIC_POSE_FUSED, t, xyz, score, is_val, run, j)
    return {"frames": len(t), "vision_missing": int((~used).sum()),
            "imu_missing": int((~np.isfinite(i.xyz).all(axis=2)).sum()),
            "ms_per_frame": round(1000 * wall / max(len(t), 1), 4)}
