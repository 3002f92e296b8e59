"""Estimate logs joined on log time, and the EKF / DNN fusion of vision and IMU poses.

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
from cbtools.pose.estimates import Keypoints, read_keypoints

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


def frame_times(*kps: Keypoints | None) -> np.ndarray:
    """Sorted union of the log times of the given topics."""
    ts = [k.t_ns for k in kps if k is not None]
    return np.unique(np.concatenate(ts)) if ts else np.zeros(0, np.int64)


def split_of(t_ns: np.ndarray, *kps: Keypoints | None) -> tuple[np.ndarray, np.ndarray]:
    """(is_val (N,), run (N,)) of each frame from the first topic that has the frame."""
    is_val = np.zeros(len(t_ns), bool)
    run = np.zeros(len(t_ns), np.int64)
    done = np.zeros(len(t_ns), bool)
    for k in kps:
        if k is None:
            continue
        rows = k.index_of(t_ns)
        new = (rows >= 0) & ~done
        is_val[new], run[new] = k.is_val[rows[new]], k.run[rows[new]]
        done |= new
    return is_val, run


def run_segments(t_ns: np.ndarray, run: np.ndarray) -> list[np.ndarray]:
    """Row indices of each collection run, in time order: a new segment where the run
    changes (so a run seen twice apart in time is two sequences)."""
    if not len(t_ns):
        return []
    cut = np.flatnonzero(np.diff(run) != 0) + 1
    return np.split(np.arange(len(t_ns)), cut)


def segment_dt(t_ns: np.ndarray) -> float:
    """s between frames of one sequence: the median difference (1 s for a single frame)."""
    d = np.diff(t_ns)
    d = d[d > 0]
    return float(np.median(d)) * 1e-9 if len(d) else 1.0


def ekf_fuse(t_ns: np.ndarray, run: np.ndarray, imu: np.ndarray, vision: np.ndarray,
             q: float, r: float, p0: float | None) -> np.ndarray:
    """(N, K, 3) m: `ekf.fuse_ekf` run afresh on each collection run's frames.

    t_ns, run (N,) sorted by time; imu, vision (N, K, 3) m, NaN missing.
    """
    from cbtools.pose.ekf import fuse_ekf

    out = np.full_like(imu, np.nan)
    for rows in run_segments(t_ns, run):
        out[rows] = fuse_ekf(imu[rows], vision[rows], segment_dt(t_ns[rows]), q, r, p0)
    return out


def fused_score(vision_score: np.ndarray, imu: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """(N, K): the larger of the vision score used and 1 where the IMU keypoint is present;
    0 where nothing was fused (NaN) or the position is only predicted."""
    s = np.maximum(np.nan_to_num(vision_score), np.isfinite(imu).all(axis=2).astype(np.float64))
    return np.where(np.isfinite(xyz).all(axis=2), s, 0.0)


def model_inputs(paths: list[Path]) -> list[Path]:
    """The inputs that are model logs (a cbtools.model record)."""
    from cbtools.model_log import MODEL_RECORD

    out = []
    for p in paths:
        with LogReader(p) as r:
            if MODEL_RECORD in r.metadata():
                out.append(p)
    return out


def training_samples(j: Joined, source_2d: str, fusion: bool, who: str):
    """(Samples, is_val (N,), 2D topic used) of one dataset's truth frames."""
    from cbtools.pose.lift import Samples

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
