"""train-3d, infer-3d, train-fusion and fuse (issue 12): thin adapters; heavy imports inside."""

from __future__ import annotations

import time

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose.lift_config import (
    FuseConfig,
    Infer3DConfig,
    Train3DConfig,
    TrainFusionConfig,
)
from cbtools.stage import StageContext, stage

TRAIN_TOPICS = {"loss": "/train/loss", "val_loss": "/train/val_loss", "lr": "/train/lr"}
"""Per epoch e, at log time e s, one sensor_msgs/msg/JointState per metric (name: the metric,
position: its value), as train-2d writes them: the epoch's mean Eq 2.2 loss (standardised
outputs) on the augmented training split, the loss on the held-out split (NaN without one;
only measured, never used to choose anything), the learning rate at the epoch's end."""
JOINT_STATE = "sensor_msgs/msg/JointState"


def _scalars(t_ns: int, names, values) -> dict:
    from cbtools.pose import messages as M

    return {"header": M.header(t_ns, ""), "name": list(names),
            "position": [float(v) for v in values], "velocity": [], "effort": []}


def _train(ctx: StageContext, cfg, fusion: bool) -> dict:
    from cbtools.pose import constants as C
    from cbtools.pose import fuse as F
    from cbtools.pose import lift as L
    from cbtools.model_log import write_model

    who = ctx.spec.name
    topics = [C.TOPIC_KEYPOINTS_2D, C.TOPIC_KEYPOINTS_3D, C.TOPIC_POSE_2D] + ([C.TOPIC_POSE_IMU] if fusion else [])
    parts = [F.training_samples(j, cfg.source_2d, fusion, who) for j in F.datasets(ctx.inputs, topics, who)]
    with_cam = [s.cams is not None for s, _, _ in parts]
    if any(with_cam) and not all(with_cam):
        raise BadInput(f"{who}: some datasets have {C.TOPIC_CAMERA_INFO} and some not; give "
                       "all or none (the 2D inputs would mix normalised coordinates and px)")

    def cat(attr):
        vals = [getattr(s, attr) for s, _, _ in parts]
        return None if vals[0] is None else np.concatenate(vals)

    every = L.Samples(cat("xy"), cat("score"), cat("cams"), cat("xyz"), cat("imu"))
    is_val = np.concatenate([v for _, v, _ in parts])
    whole = np.isfinite(every.xyz).all(axis=(1, 2)) & (np.isfinite(every.xy).all(axis=2).any(axis=1))
    train_rows, held_rows = np.flatnonzero(~is_val & whole), np.flatnonzero(is_val & whole)
    if len(train_rows) < 2:
        raise BadInput(f"{who}: {len(train_rows)} training frames (is_validation false, with 3D "
                       f"truth and 2D input) in {', '.join(map(str, ctx.inputs))}; need at least 2")
    aug = L.Augment(cfg.noise_px, cfg.drop_p, cfg.corrupt_p, getattr(cfg, "imu_drop_p", 0.0))
    settings = L.TrainSettings(cfg.epochs, cfg.batch, cfg.width, cfg.blocks, cfg.dropout, cfg.lr,
                               cfg.decay_rate, cfg.decay_steps, aug, getattr(cfg, "imu_skip", False))
    tr, ho = every.take(train_rows), every.take(held_rows)
    net, arch, stats, history, wall = L.train(tr, ho, fusion, settings, 0 if ctx.seed is None else ctx.seed,
                                              lambda it, total: ctx.progress(it, total, who))
    camera = None
    if tr.cams is not None and np.allclose(tr.cams, tr.cams[0]):
        camera = [float(v) for v in tr.cams[0]]
    extra = {"keypoints": list(C.KEYPOINTS), "coords": "camera" if tr.cams is not None else "pixels",
             "camera": camera, "source_2d": sorted({t for _, _, t in parts}),
             "train_frames": len(tr), "held_out_frames": len(ho), **stats.to_dict()}
    err_tr = L.mean_error_mm(L.predict(net, tr, stats), tr.xyz)
    err_ho = L.mean_error_mm(L.predict(net, ho, stats), ho.xyz) if len(ho) else float("nan")
    with ctx.writer() as w:
        for e, values in enumerate(history, start=1):
            t = e * 1_000_000_000
            for (name, topic), v in zip(TRAIN_TOPICS.items(), values):
                w.write(topic, JOINT_STATE, _scalars(t, (name,), (v,)), t)
        write_model(w, "fusion" if fusion else "pose3d", arch, net.state_dict(), extra)
    return {"train_frames": len(tr), "held_out_frames": len(ho), "epochs": cfg.epochs,
            "loss": round(history[-1][0], 6), "held_out_loss": round(history[-1][1], 6),
            "train_error_mm": round(err_tr, 2), "held_out_error_mm": round(err_ho, 2),
            "s_per_epoch": round(wall / cfg.epochs, 3)}


@stage("train-3d", config=Train3DConfig, version="1")
def train3d_stage(ctx: StageContext, cfg: Train3DConfig) -> dict:
    """§2.4.2 lifting network trained on the training split (Eq 2.2, Adam + decay)."""
    return _train(ctx, cfg, fusion=False)


@stage("train-fusion", config=TrainFusionConfig, version="1")
def train_fusion_stage(ctx: StageContext, cfg: TrainFusionConfig) -> dict:
    """Fig 2.8 DNN fusion: the lifting network with the IMU pose at the last residual."""
    return _train(ctx, cfg, fusion=True)


def _model(ctx, kind: str, who: str):
    """The net and normalisation of the model log ctx.inputs[0], and its extra."""
    from cbtools.pose import lift as L
    from cbtools.pose.estimates import K
    from cbtools.model_log import read_model

    model = read_model(ctx.inputs[0], kind, who)
    skip = kind == "fusion" and model.extra.get("imu_skip") is True
    want = {"n_in": 4 * K if skip else 3 * K, "n_out": 3 * K, "n_imu": 4 * K if kind == "fusion" else 0}
    got = {k: model.arch.get(k, 0) for k in want}
    if got != want:
        raise BadInput(f"{ctx.inputs[0]}: a LiftingNet with {got}; {who} needs {want} "
                       f"({K} keypoints: 2D + score in, x, y, z out)")
    net = model.build()
    try:
        stats = L.Stats.from_dict(model.extra, kind == "fusion")
    except (KeyError, TypeError, ValueError) as e:
        raise BadInput(f"{ctx.inputs[0]}: the model's normalisation (record 'cbtools.model' "
                       f"field 'extra') is unusable: {e}") from None
    return net, stats, model.extra


def _cams(extra: dict, who: str, j, t_ns):
    """The (N, 4) intrinsics the model's inputs need at t_ns (None: px inputs): the inputs'
    camera info, else the one camera the model was trained with."""
    if extra.get("coords") == "pixels":
        return None
    if j.cams is not None:
        return j.cams.intrinsics(t_ns)
    cam = extra.get("camera")
    if isinstance(cam, list) and len(cam) == 4 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in cam) \
            and cam[0] > 0 and cam[1] > 0:
        return np.tile(np.asarray(cam, np.float64), (len(t_ns), 1))
    raise BadInput(f"{who}: the model takes normalised image coordinates but no input has "
                   "/camera/camera_info and the model was trained on several cameras; add the "
                   "log with the camera info as an input")


def _write3d(ctx, topic, t_ns, xyz, score, is_val, run, j) -> None:
    from cbtools.pose import messages as M
    from cbtools.pose.estimates import keypoints3d_estimate

    P = j.cams.at(t_ns) if j.cams is not None else None
    with ctx.writer() as w:
        for i, t in enumerate(t_ns):
            msg = keypoints3d_estimate(int(t), xyz[i], score[i], None if P is None else P[i],
                                       bool(is_val[i]), int(run[i]))
            w.write(topic, M.KP3D, msg, log_time_ns=int(t))


def _min_keypoints(xy, score, n):
    """xy, score with frames of fewer than n keypoints made wholly missing."""
    few = np.isfinite(xy).all(axis=2).sum(axis=1) < n
    return np.where(few[:, None, None], np.nan, xy), np.where(few[:, None], 0.0, score), few


@stage("infer-3d", config=Infer3DConfig, version="1")
def infer3d_stage(ctx: StageContext, cfg: Infer3DConfig) -> dict:
    """One /pose3d/keypoints per /pose2d/keypoints, at its log time."""
    from cbtools.pose import constants as C
    from cbtools.pose import fuse as F
    from cbtools.pose import lift as L

    if len(ctx.inputs) < 2:
        raise BadInput(f"infer-3d takes a train-3d model and an infer-2d output, got {len(ctx.inputs)} input(s)")
    net, stats, extra = _model(ctx, "pose3d", "infer-3d")
    j = F.join(ctx.inputs[1:], [C.TOPIC_POSE_2D])
    est = j.need(C.TOPIC_POSE_2D, "infer-3d", "an infer-2d output")
    cams = _cams(extra, "infer-3d", j, est.t_ns)
    xy, score, few = _min_keypoints(est.xy, est.score, cfg.min_keypoints)
    start = time.perf_counter()
    xyz = L.predict(net, L.Samples(xy, score, cams), stats)
    wall = time.perf_counter() - start
    present = np.isfinite(xy).all(axis=2)
    xyz = np.where(present[..., None], xyz, np.nan)
    _write3d(ctx, C.TOPIC_POSE_3D, est.t_ns, xyz, np.where(present, score, 0.0), est.is_val, est.run, j)
    return {"frames": len(est), "frames_missing": int(few.sum()),
            "keypoints_missing": int((~present).sum()),
            "ms_per_frame": round(1000 * wall / max(len(est), 1), 4)}


@stage("fuse", config=FuseConfig, version="1")
def fuse_stage(ctx: StageContext, cfg: FuseConfig) -> dict:
    """EKF (Fig 2.9/2.10) or DNN (Fig 2.8) fusion of the vision and IMU poses."""
    from cbtools.pose import constants as C
    from cbtools.pose import fuse as F
    from cbtools.pose import lift as L

    who = f"fuse --method {cfg.method}"
    data = ctx.inputs[1:] if cfg.method == "dnn" else ctx.inputs
    if cfg.method == "ekf" and F.model_inputs(ctx.inputs):
        raise BadInput(f"{F.model_inputs(ctx.inputs)[0]}: a model log; fuse --method ekf takes no model")
    if not data:
        raise BadInput(f"{who} needs logs with the estimates, got none")
    if cfg.method == "dnn":
        net, stats, extra = _model(ctx, "fusion", who)
    vision_topic = C.TOPIC_POSE_2D if cfg.method == "dnn" else C.TOPIC_POSE_3D
    j = F.join(data, [vision_topic, C.TOPIC_POSE_IMU, C.TOPIC_KEYPOINTS_2D])
    vis = j.need(vision_topic, who, "the infer-2d output" if cfg.method == "dnn" else "the infer-3d output")
    imu = j.need(C.TOPIC_POSE_IMU, who, "the imu-pose output")
    t = F.frame_times(vis, imu)
    is_val, run = F.split_of(t, j.get(C.TOPIC_KEYPOINTS_2D), vis, imu)
    v, i = vis.aligned(t), imu.aligned(t)
    if cfg.method == "ekf":
        import cbtools.pose.ekf  # noqa: F401  (filterpy's import is not fusion time)

        used = np.isfinite(v.xyz).all(axis=2) & (v.score >= cfg.min_score)
        vxyz = np.where(used[..., None], v.xyz, np.nan)
        start = time.perf_counter()
        xyz = F.ekf_fuse(t, run, i.xyz, vxyz, cfg.q, cfg.r, cfg.p0 or None)
        wall = time.perf_counter() - start
    else:
        cams = _cams(extra, who, j, t)
        xy, score, few = _min_keypoints(v.xy, v.score, cfg.min_keypoints)
        used = np.isfinite(xy).all(axis=2)
        start = time.perf_counter()
        xyz = L.predict(net, L.Samples(xy, score, cams, imu=i.xyz), stats)
        wall = time.perf_counter() - start
        nothing = few & ~np.isfinite(i.xyz).all(axis=2).any(axis=1)
        xyz[nothing] = np.nan
    score = F.fused_score(np.where(used, v.score, 0.0), i.xyz, xyz)
    _write3d(ctx, C.TOPIC_POSE_FUSED, t, xyz, score, is_val, run, j)
    return {"frames": len(t), "vision_missing": int((~used).sum()),
            "imu_missing": int((~np.isfinite(i.xyz).all(axis=2)).sum()),
            "ms_per_frame": round(1000 * wall / max(len(t), 1), 4)}
