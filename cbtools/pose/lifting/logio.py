"""The lifting stages' logs (train-3d, infer-3d; train-fusion and fuse use them too): estimate
logs joined on log time, a dataset's training samples, the model log a training run writes,
a model read back, and the 3D estimates written.

Joining rule (train-3d, train-fusion, infer-3d, fuse): the keypoint topics a stage reads may
come from any of its input logs; each image's messages share its log time, so the topics are
joined on log time. Within one dataset a topic may come from one input only (BadInput
otherwise). For the training stages, each input holding the truth ``/pose/keypoints3d``
starts a new dataset and the inputs after it without truth (an imu-pose or infer-2d output)
join that dataset: ``train-fusion lab.mcap lab_imu.mcap lab_2d.mcap site.mcap site_imu.mcap``.
Camera models come from ``/camera/camera_info`` of any input of the dataset (the latest at or
before each frame, else the first).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.log import LogReader
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose.estimates import K, Keypoints, keypoints3d_estimate, read_keypoints

DIMS = {C.TOPIC_KEYPOINTS_2D: 2, C.TOPIC_KEYPOINTS_3D: 3, C.TOPIC_POSE_2D: 2,
        C.TOPIC_POSE_3D: 3, C.TOPIC_POSE_IMU: 3, C.TOPIC_POSE_FUSED: 3}


@dataclass
class CameraTrack:
    """The camera models of a log: t_ns (M,) and P (M, 3, 4)."""

    t_ns: np.ndarray
    P: np.ndarray

    def at(self, t_ns: np.ndarray) -> np.ndarray:
        """(N, 3, 4) the model in force at each time (the first before any)."""
        i = np.clip(np.searchsorted(self.t_ns, np.asarray(t_ns, np.int64), side="right") - 1,
                    0, len(self.t_ns) - 1)
        return self.P[i]

    def intrinsics(self, t_ns: np.ndarray) -> np.ndarray:
        """(N, 4) fx, fy, cx, cy px at each time."""
        P = self.at(t_ns)
        return np.stack([P[:, 0, 0], P[:, 1, 1], P[:, 0, 2], P[:, 1, 2]], axis=1)


def read_cameras(reader) -> CameraTrack | None:
    if C.TOPIC_CAMERA_INFO not in reader.topics():
        return None
    reader.require(C.TOPIC_CAMERA_INFO, M.CAMERA_INFO)
    t, P = [], []
    for m in reader.messages(C.TOPIC_CAMERA_INFO):
        t.append(m.log_time_ns)
        P.append(M.camera_model(m.msg, M.where(reader.path, C.TOPIC_CAMERA_INFO, m.log_time_ns))[2])
    if not t:
        return None
    order = np.argsort(np.asarray(t, np.int64), kind="stable")
    return CameraTrack(np.asarray(t, np.int64)[order], np.asarray(P)[order])


@dataclass
class Joined:
    """One dataset: the keypoint topics of some input logs, each from one log."""

    paths: list[Path]
    topics: dict[str, Keypoints] = field(default_factory=dict)
    cams: CameraTrack | None = None

    def get(self, topic: str) -> Keypoints | None:
        return self.topics.get(topic)

    def need(self, topic: str, who: str, why: str = "") -> Keypoints:
        if topic not in self.topics:
            names = ", ".join(str(p) for p in self.paths)
            raise BadInput(f"{who}: no input among {names} has topic {topic}"
                           f"{' (' + why + ')' if why else ''}")
        return self.topics[topic]


def join(paths: list[Path], topics) -> Joined:
    """The ``topics`` found in ``paths``, joined (see module doc)."""
    j = Joined(list(paths))
    for p in paths:
        with LogReader(p) as r:
            have = r.topics()
            for topic in topics:
                if topic in have:
                    if topic in j.topics:
                        raise BadInput(f"{p}: topic {topic} is also in {j.topics[topic].path}; "
                                       "each topic of a dataset must come from one input")
                    j.topics[topic] = read_keypoints(r, topic, DIMS[topic])
            if j.cams is None:
                j.cams = read_cameras(r)
    return j


def datasets(paths: list[Path], topics, who: str) -> list[Joined]:
    """Training inputs grouped into datasets: each log with /pose/keypoints3d starts one."""
    groups: list[list[Path]] = []
    for p in paths:
        with LogReader(p) as r:
            truth = C.TOPIC_KEYPOINTS_3D in r.topics()
        if truth:
            groups.append([p])
        elif not groups:
            raise BadInput(f"{p}: {who} needs a log with the truth {C.TOPIC_KEYPOINTS_3D} "
                           "(an annotate output) first; logs without it join the dataset before them")
        else:
            groups[-1].append(p)
    if not groups:
        raise BadInput(f"{who} needs at least one annotated log")
    return [join(g, topics) for g in groups]


def training_samples(j: Joined, source_2d: str, fusion: bool, who: str):
    """(Samples, is_val (N,), 2D topic used) of one dataset's truth frames."""
    from cbtools.pose.lifting.lift import Samples

    truth = j.need(C.TOPIC_KEYPOINTS_3D, who, "the annotation's 3D truth")
    t = truth.t_ns
    if source_2d == "estimate" or (source_2d == "auto" and j.get(C.TOPIC_POSE_2D) is not None):
        src = j.need(C.TOPIC_POSE_2D, who, "an infer-2d output, for --source-2d estimate")
    else:
        src = j.need(C.TOPIC_KEYPOINTS_2D, who, "the annotation's 2D keypoints")
    kp = src.aligned(t)
    imu = None
    if fusion:
        imu = j.need(C.TOPIC_POSE_IMU, who, "an imu-pose output").aligned(t).xyz
    cams = j.cams.intrinsics(t) if j.cams is not None else None
    return Samples(kp.xy, kp.score, cams, truth.xyz, imu), truth.is_val.copy(), src.topic


TRAIN_TOPICS = {"loss": "/train/loss", "val_loss": "/train/val_loss", "lr": "/train/lr"}
"""Per epoch e, at log time e s, one sensor_msgs/msg/JointState per metric (name: the metric,
position: its value), as train-2d writes them: the epoch's mean Eq 2.2 loss (standardised
outputs) on the augmented training split, the loss on the held-out split (NaN without one;
only measured, never used to choose anything), the learning rate at the epoch's end."""


def _scalars(t_ns: int, names, values) -> dict:
    return {"header": M.header(t_ns, ""), "name": list(names),
            "position": [float(v) for v in values], "velocity": [], "effort": []}


def train_and_write(ctx, cfg, fusion: bool) -> dict:
    """train-3d (fusion False) or train-fusion (True): read the datasets of ctx.inputs, train,
    write the model log with the per-epoch metrics; the stage's figures."""
    from cbtools.model_log import write_model
    from cbtools.pose.lifting import lift as L

    who = ctx.spec.name
    topics = [C.TOPIC_KEYPOINTS_2D, C.TOPIC_KEYPOINTS_3D, C.TOPIC_POSE_2D] + ([C.TOPIC_POSE_IMU] if fusion else [])
    parts = [training_samples(j, cfg.source_2d, fusion, who) for j in datasets(ctx.inputs, topics, who)]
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
                                              lambda it, total, **kw: ctx.progress(it, total, who, unit="epoch", **kw))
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
                w.write(topic, M.JOINT_STATE, _scalars(t, (name,), (v,)), t)
        write_model(w, "fusion" if fusion else "pose3d", arch, net.state_dict(), extra)
    return {"train_frames": len(tr), "held_out_frames": len(ho), "epochs": cfg.epochs,
            "loss": round(history[-1][0], 6), "held_out_loss": round(history[-1][1], 6),
            "train_error_mm": round(err_tr, 2), "held_out_error_mm": round(err_ho, 2),
            "s_per_epoch": round(wall / cfg.epochs, 3)}


def load_model(ctx, kind: str, who: str):
    """The net and normalisation of the model log ctx.inputs[0], and its extra."""
    from cbtools.model_log import read_model
    from cbtools.pose.lifting import lift as L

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


def model_cams(extra: dict, who: str, j, t_ns):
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


def write3d(ctx, topic, t_ns, xyz, score, is_val, run, j) -> None:
    """The 3D estimates (N frames) on topic of the stage's output, at their log times."""
    P = j.cams.at(t_ns) if j.cams is not None else None
    with ctx.writer() as w:
        for i, t in enumerate(t_ns):
            msg = keypoints3d_estimate(int(t), xyz[i], score[i], None if P is None else P[i],
                                       bool(is_val[i]), int(run[i]))
            w.write(topic, M.KP3D, msg, log_time_ns=int(t))


def min_keypoints(xy, score, n):
    """xy, score with frames of fewer than n keypoints made wholly missing."""
    few = np.isfinite(xy).all(axis=2).sum(axis=1) < n
    return np.where(few[:, None, None], np.nan, xy), np.where(few[:, None], 0.0, score), few
