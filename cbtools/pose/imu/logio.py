"""imu-pose between logs: the IMU samples, /tf and camera info of a log in, the
/pose_imu/keypoints of every image out (the method: cbtools.pose.imu.kinematics).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.errors import BadInput
from cbtools.log.frame import read_frame
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose.constants import IMU_BODIES
from cbtools.pose.estimates import keypoints3d_estimate, read_keypoints
from cbtools.pose.imu.kinematics import imu_keypoints, orientations_at, root_frame
from cbtools.pose.tftree import QUATERNION_TOLERANCE, TfTree
from cbtools.sim.excavator import Rig, make_rig


def _rig(reader, machine: str) -> Rig:
    if not machine:
        if C.TOPIC_LABELS not in reader.topics():
            raise BadInput(f"{reader.path}: no {C.TOPIC_LABELS} to say which machine this is; "
                           "give --machine excavator or --machine kuka-bucket")
        first = next(iter(reader.messages(C.TOPIC_LABELS)), None)
        machine = str(first.msg.machine) if first is not None else ""
    try:
        return make_rig(machine)
    except ValueError as exc:
        raise BadInput(f"{reader.path}: {exc}") from None


def _imu_samples(reader, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(t_ns (M,), quat (M, 4)) of one IMU topic, sorted; BadInput for a non-unit quaternion."""
    reader.require(topic, M.IMU)
    f = read_frame(reader.path, topic)
    t = f["log_time"].to_numpy().astype(np.int64)
    q = np.column_stack([f[f"orientation_{c}"].to_numpy() for c in "xyzw"]).astype(np.float64)
    norm = np.linalg.norm(q, axis=1)
    bad = ~(np.isfinite(norm) & (np.abs(norm - 1.0) <= QUATERNION_TOLERANCE))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise BadInput(f"{M.where(reader.path, topic, int(t[i]))}: orientation (x, y, z, w) = "
                       f"({', '.join(f'{v:g}' for v in q[i])}) is not a unit quaternion")
    order = np.argsort(t, kind="stable")
    return t[order], (q / norm[:, None])[order]


def _frame_times(reader) -> np.ndarray:
    for topic in (C.TOPIC_IMAGE, C.TOPIC_IMAGE_COMPRESSED, C.TOPIC_KEYPOINTS_3D, C.TOPIC_CAMERA_INFO):
        if topic in reader.topics():
            t = np.unique(np.array([m.log_time for _, m in reader.raw_messages(topic)], dtype=np.int64))
            if len(t):
                return t
    raise BadInput(f"{reader.path}: no images ({C.TOPIC_IMAGE} or {C.TOPIC_IMAGE_COMPRESSED}) "
                   f"or {C.TOPIC_CAMERA_INFO} to give the image times")


@dataclass
class ImuPose:
    """The estimate of one log, one row per image: ready to write."""

    t_ns: np.ndarray
    xyz: np.ndarray
    """(N, K, 3) m, camera optical frame, NaN where missing."""
    P: np.ndarray
    """(N, 3, 4) camera matrix of each image."""
    is_val: np.ndarray
    run: np.ndarray
    machine: str
    imus: int

    @property
    def score(self) -> np.ndarray:
        return np.isfinite(self.xyz).all(axis=2).astype(np.float64)

    def write(self, w) -> None:
        score = self.score
        for i, t in enumerate(self.t_ns):
            P = self.P[i] if np.isfinite(self.P[i]).all() else None
            w.write(C.TOPIC_POSE_IMU, M.KP3D, keypoints3d_estimate(
                int(t), self.xyz[i], score[i], P, bool(self.is_val[i]), int(self.run[i])),
                log_time_ns=int(t))

    @property
    def figures(self) -> dict:
        score = self.score
        return {"frames": len(self.t_ns), "machine": self.machine,
                "complete": int(score.all(axis=1).sum()),
                "missing_keypoints": int((score == 0).sum()), "imus": self.imus}


def imu_pose(reader, machine: str = "", max_gap: float = 1.5, progress=lambda x, **k: x) -> ImuPose:
    """The IMU pose at every image of an open LogReader (BadInput before anything is written)."""
    rig = _rig(reader, machine)
    topics = {b: C.imu_topic(b) for b in IMU_BODIES if C.imu_topic(b) in reader.topics()}
    if not topics:
        raise BadInput(f"{reader.path}: no IMU topic ({', '.join(C.imu_topic(b) for b in IMU_BODIES)})")
    for topic, schema in ((C.TOPIC_TF, M.TF), (C.TOPIC_CAMERA_INFO, M.CAMERA_INFO)):
        reader.require(topic, schema)
    times = _frame_times(reader)
    index = {int(t): i for i, t in enumerate(times)}
    n, root = len(times), root_frame(rig)
    world_R_root = np.full((n, 3, 3), np.nan)
    root_p_cabin = np.full((n, 3), np.nan)
    opt_T_root = np.full((n, 4, 4), np.nan)
    for m in progress(reader.messages(C.TOPIC_TF), description="imu-pose: tf"):
        i = index.get(m.log_time_ns)
        if i is None:
            continue
        tree = TfTree(M.where(reader.path, C.TOPIC_TF, m.log_time_ns))
        tree.add_message(m.msg)
        world_R_root[i] = tree.lookup(C.WORLD_FRAME, root)[:3, :3]
        root_p_cabin[i] = tree.lookup(root, "cabin")[:3, 3]
        opt_T_root[i] = tree.lookup(C.CAMERA_OPTICAL_FRAME, root)
    missing = np.flatnonzero(~np.isfinite(opt_T_root[:, 0, 0]))
    if len(missing):
        raise BadInput(f"{M.where(reader.path, C.TOPIC_TF, int(times[missing[0]]))}: no /tf message "
                       "at this image's time (the camera pose and the base are read from it)")
    P = np.full((n, 3, 4), np.nan)
    info_t, info_P = [], []
    for m in reader.messages(C.TOPIC_CAMERA_INFO):
        info_t.append(m.log_time_ns)
        info_P.append(M.camera_model(m.msg, M.where(reader.path, C.TOPIC_CAMERA_INFO, m.log_time_ns))[2])
    k = np.searchsorted(np.asarray(info_t, dtype=np.int64), times, side="right") - 1
    P[k >= 0] = np.asarray(info_P)[k[k >= 0]] if info_P else np.nan
    imu_R = {b: np.full((n, 3, 3), np.nan) for b in IMU_BODIES}
    for b, topic in topics.items():
        imu_R[b] = orientations_at(times, *_imu_samples(reader, topic), max_gap=max_gap)
    kp_root = imu_keypoints(rig, world_R_root, imu_R, root_p_cabin)
    kp = np.einsum("nij,nkj->nki", opt_T_root[:, :3, :3], kp_root) + opt_T_root[:, None, :3, 3]
    truth = read_keypoints(reader, C.TOPIC_KEYPOINTS_3D, 3, required=False)
    truth = truth.aligned(times) if truth is not None else None
    runs = _capture_runs(reader, times) if truth is None else truth.run
    is_val = truth.is_val if truth is not None else np.zeros(n, bool)
    return ImuPose(times, kp, P, is_val, runs, rig.name, len(topics))


def _capture_runs(reader, times: np.ndarray) -> np.ndarray:
    runs = np.zeros(len(times), dtype=np.int64)
    if C.TOPIC_CAPTURE in reader.topics():
        by_t = {m.log_time_ns: int(m.msg.run) for m in reader.messages(C.TOPIC_CAPTURE)}
        runs = np.array([by_t.get(int(t), 0) for t in times], dtype=np.int64)
    return runs
