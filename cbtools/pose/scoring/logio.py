"""score-pose's logs: the truth and the estimates read (labels as cbtools.pose.scoring.score
says), scored, and the errors log written (per-frame series, the JSON on /score/summary) and
read back."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose.scoring.score import Scored, Source, Truth, score

BASE_LABEL = {C.TOPIC_POSE_2D: "vision2d", C.TOPIC_POSE_3D: "vision", C.TOPIC_POSE_IMU: "imu",
              C.TOPIC_POSE_FUSED: "fused"}
TOPIC_SUMMARY = "/score/summary"
"""std_msgs/String: the score-pose JSON result."""


def _per_frame(reader, topic: str, times: np.ndarray, value, fill, dtype=object) -> np.ndarray:
    out = np.full(len(times), fill, dtype=dtype)
    if topic not in reader.topics():
        return out
    idx = {int(t): i for i, t in enumerate(times)}
    for m in reader.messages(topic):
        i = idx.get(m.log_time_ns)
        if i is not None:
            out[i] = value(m)
    return out


def read_truth(reader) -> Truth:
    from cbtools.pose import messages as M
    from cbtools.pose.estimates import read_keypoints
    from cbtools.pose.tftree import TfTree

    k3 = read_keypoints(reader, C.TOPIC_KEYPOINTS_3D, 3, required=False)
    k2 = read_keypoints(reader, C.TOPIC_KEYPOINTS_2D, 2, required=False)
    if k3 is None and k2 is None:
        raise BadInput(f"{reader.path}: no truth keypoints ({C.TOPIC_KEYPOINTS_2D} or "
                       f"{C.TOPIC_KEYPOINTS_3D}); give an annotated log first")
    base = k3 if k3 is not None else k2
    t = base.t_ns
    if not len(t):
        raise BadInput(f"{reader.path}: {base.topic} has no messages to score against")
    k2 = k2.aligned(t) if k2 is not None else None
    k3 = k3.aligned(t) if k3 is not None else None
    uv = k2.xy if k2 is not None else k3.xy
    inside = (k2.visibility != C.VIS_OUTSIDE) if k2 is not None else np.isfinite(uv).all(axis=2)

    def focal(m):
        P = M.camera_model(m.msg, M.where(reader.path, C.TOPIC_CAMERA_INFO, m.log_time_ns))[2]
        return (P[0, 0] + P[1, 1]) / 2

    def pose(m):
        tree = TfTree(M.where(reader.path, C.TOPIC_TF, m.log_time_ns))
        tree.add_message(m.msg)
        return tree.lookup(C.WORLD_FRAME, C.CAMERA_OPTICAL_FRAME)

    world_T = _per_frame(reader, C.TOPIC_TF, t, pose, None)
    world_T = np.stack([w if w is not None else np.full((4, 4), np.nan) for w in world_T])
    machine = ""
    if C.TOPIC_LABELS in reader.topics():
        first = next(iter(reader.messages(C.TOPIC_LABELS)), None)
        machine = str(first.msg.machine) if first is not None else ""
    return Truth(Path(reader.path), t, uv, inside, k3.xyz if k3 is not None else None,
                 _per_frame(reader, C.TOPIC_CAMERA_INFO, t, focal, np.nan, np.float64), world_T,
                 _per_frame(reader, C.TOPIC_CAPTURE, t, lambda m: str(m.msg.camera_mode), ""),
                 _per_frame(reader, C.TOPIC_OCCLUSION, t, lambda m: int(m.msg.point), 0, np.int64),
                 base.is_val, machine)


def _method(reader) -> str:
    prov = reader.provenance() or {}
    params = prov.get("params") if isinstance(prov.get("params"), dict) else {}
    text = re.sub(r"[^a-z0-9_]", "", str(params.get("method", "")).lower())[:32]
    return text


def read_sources(paths: list[Path], truth: Truth) -> list[Source]:
    from cbtools.log import LogReader
    from cbtools.pose.estimates import read_keypoints

    out: list[Source] = []
    seen: set[str] = set()
    for path in paths:
        with LogReader(path) as reader:
            for topic in C.ESTIMATE_TOPICS:
                if topic not in reader.topics():
                    continue
                kp = read_keypoints(reader, topic, 2 if topic == C.TOPIC_POSE_2D else 3)
                rows = kp.index_of(truth.t_ns)
                if not (rows >= 0).any():
                    raise BadInput(f"{reader.path}: none of the {len(kp)} messages on {topic} is "
                                   f"at a frame time of the truth {truth.path}")
                method = _method(reader) if topic == C.TOPIC_POSE_FUSED else ""
                label = method or BASE_LABEL[topic]
                n, unique = 2, label
                while unique in seen:
                    unique, n = f"{label}-{n}", n + 1
                seen.add(unique)
                out.append(Source(unique, topic, Path(path), method, rows, kp.take(rows).points))
    out.sort(key=lambda src: C.ESTIMATE_TOPICS.index(src.topic))   # the seed's column order
    if not out:
        raise BadInput(f"no estimate topic ({', '.join(C.ESTIMATE_TOPICS)}) in "
                       f"{', '.join(str(p) for p in paths)}")
    return out


def score_logs(truth_path: Path, est_paths: list[Path], split: str = "auto",
               alpha: float = 0.5) -> Scored:
    """Read the truth and every estimate (the truth log's own included) and score them."""
    from cbtools.log import LogReader

    with LogReader(truth_path) as reader:
        truth = read_truth(reader)
    return score(truth, read_sources([Path(truth_path), *map(Path, est_paths)], truth), split, alpha)


def write_errors(w, scored: Scored) -> None:
    """Per-frame errors as sensor_msgs/JointState series (name = keypoint or axis, position =
    the error: px, mm; Rerun plots one curve per name), then the JSON on /score/summary."""
    from cbtools.pose import messages as M

    for t, topic, names, values in scored.series:
        w.write(topic, M.JOINT_STATE, {"header": M.header(t, C.CAMERA_OPTICAL_FRAME), "name": names,
                                       "position": np.asarray(values, dtype=np.float64),
                                       "velocity": [], "effort": []}, log_time_ns=t)
    last = int(scored.truth.t_ns[-1])
    w.write(TOPIC_SUMMARY, M.STRING, {"data": json.dumps(scored.result, sort_keys=True)},
            log_time_ns=last)


def read_result(path: Path) -> dict:
    """The JSON result a score-pose log holds."""
    from cbtools.log import LogReader

    with LogReader(path) as reader:
        msg = next(iter(reader.messages(TOPIC_SUMMARY)), None)
        if msg is None:
            raise BadInput(f"{path}: no {TOPIC_SUMMARY}; not a score-pose log")
        return json.loads(msg.msg.data)
