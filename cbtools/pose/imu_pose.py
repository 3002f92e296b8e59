"""The sensor-based pose of §2.4.3: forward kinematics from the four IMU orientations.

Inputs per image (log time t of the image):

* the IMU orientations ``world_q_body`` of the cabin, boom, stick and bucket bodies
  (``/imu/<body>``, sensor_msgs/Imu orientation; body = the rig's ``imu_frames`` link:
  excavator ``excavator/upper``, ``boom``, ``stick``, ``bucket``; kuka-bucket ``kr120/link_1``,
  ``link_2``, ``link_3`` and the ``bucket`` tool). They include the simulated heading
  (magnetometer) drift: *the cabin yaw comes from the cabin IMU*, so its drift moves the
  whole arm about the swing axis, as it does on the real machine (§2.6.2: the X/Y error grows
  with the yaw drift while Z stays put).
* from ``/tf`` (truth) only the base: ``world_T_root`` of the machine's root link
  (``excavator/base_link``, ``kr120/base_link``: where the machine stands, the reference of
  the swing angle) and the position of the ``cabin`` keypoint frame (the boom foot pin;
  KUKA: the A2 axis), and the camera pose ``root_T_camera_optical``;
* the machine's link lengths from its URDF (``cbtools.sim.excavator.make_rig``).

Method (the seed's "the 3D pose of each joint can be calculated by Forward Kinematics"):

1. Each IMU is taken at the image time: slerp between the two samples around t when they
   are at most ``max_gap`` IMU periods apart (consecutive samples: the 1-2 mm a 10 ms hold
   would cost at the bucket is not noise the seed has); across a wider gap (a dropout, the
   protocol's removed window) nothing is interpolated: the image takes the nearest sample
   only if it lies within half a period, else that body's orientation is missing.
2. Joint angles from adjacent bodies: ``parent_R_child = A Rot(a, q) B`` for the one driven
   URDF joint between them (swing/A1 between root and cabin, boom/A2, stick/A3,
   bucket/A5; the rig's held joints A4 = A6 = 0 inside A, B); q maximises
   ``tr(Rot(a, q)^T A^T M B^T)`` for the measured ``M = R_parent^T R_child``, i.e.
   ``q = atan2(<[a]x, X>, <I - a a^T, X>)``, ``X = A^T M B^T`` (the least-squares 1-DOF fit:
   off-axis noise and the heading error's off-axis part are projected out). The swing's
   parent is the truth root orientation.
3. URDF forward kinematics of those angles gives every keypoint in the root frame; then the
   base is aligned to the truth as §2.4.3 does ("the first joint (A1) is aligned with the
   ground truth A1 joint location"): the estimate is translated so its cabin keypoint lies on
   the truth cabin pin from /tf. **That position is truth**, not sensed: the cabin keypoint
   of this estimate is the truth (score 1), and Table 2.5 does not score it.
4. Into the camera optical frame with the truth camera pose; u, v through CameraInfo P.

A keypoint is missing (NaN, score 0) when an angle it depends on is: boom_stick needs the
root/cabin/boom IMUs, stick_bucket also the stick IMU, bucket_tip also the bucket IMU (an
angle needs both of its bodies). Missing samples are never filled from other times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from cbtools.pose.constants import IMU_BODIES, KEYPOINTS
from cbtools.sim.excavator import Rig

CABIN = KEYPOINTS.index("cabin")


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class JointFit:
    """parent_R_child(q) = A Rot(axis, q) B of one driven joint between two IMU bodies."""

    joint: str
    parent: str
    child: str
    A: np.ndarray
    axis: np.ndarray
    B: np.ndarray

    def angle(self, parent_R_child: np.ndarray) -> np.ndarray:
        """(N,) rad, the 1-DOF least-squares angle of measured rotations (N, 3, 3); NaN in, NaN out."""
        X = np.einsum("ji,njk,lk->nil", self.A, parent_R_child, self.B)   # A^T M B^T
        a = self.axis
        s = np.einsum("ij,nij->n", _skew(a), X)
        c = np.einsum("ij,nij->n", np.eye(3) - np.outer(a, a), X)
        return np.arctan2(s, c)


def root_frame(rig: Rig) -> str:
    return rig.machine.prefix + rig.machine.tree.root


def joint_fits(rig: Rig) -> list[JointFit]:
    """The driven joint between each pair (root, cabin), (cabin, boom), (boom, stick),
    (stick, bucket), from the URDF at the rig's held joint values."""
    q0 = {j: np.zeros(1) for j in rig.drive}
    q0.update({k: np.array([v]) for k, v in rig.fixed.items()})
    frames = {k: v[0] for k, v in rig.fk(q0).items()}
    bodies = [root_frame(rig)] + [rig.imu_frames[b] for b in IMU_BODIES]
    fits = []
    for i, name in enumerate(rig.drive):
        j = rig.machine.tree.joint(name)
        jp, jc = rig.machine.prefix + j.parent, rig.machine.prefix + j.child
        P, Cf = frames[bodies[i]][:3, :3], frames[bodies[i + 1]][:3, :3]
        before = frames[jp][:3, :3] @ j.origin[:3, :3]          # joint frame at q = 0
        fits.append(JointFit(name, bodies[i], bodies[i + 1], P.T @ before,
                             j.axis / np.linalg.norm(j.axis), frames[jc][:3, :3].T @ Cf))
    return fits


def depends(rig: Rig) -> np.ndarray:
    """(K,) index of the last joint (0 swing .. 3 bucket) each keypoint's offset from the
    cabin depends on; -1 for the cabin (truth-aligned)."""
    rng = np.random.default_rng(0)
    base = rig.joint_angles(np.array([[0.3, -0.9, -1.6, -1.8]]))
    base = {k: v + rng.normal(0, 1e-3, v.shape) for k, v in base.items()}

    def rel(q):
        p = rig.keypoint_positions(q)[0]
        return p - p[CABIN]

    ref, out = rel(base), np.full(len(KEYPOINTS), -1)
    for i, name in enumerate(rig.drive):
        q = dict(base)
        q[name] = base[name] + 0.01
        moved = np.linalg.norm(rel(q) - ref, axis=1) > 1e-9
        out[moved] = i
    return out


def orientations_at(t_ns: np.ndarray, sample_ns: np.ndarray, quat: np.ndarray,
                    max_gap: float = 1.5) -> np.ndarray:
    """(N, 3, 3) world_R_body at the image times t_ns (N,) from samples at sample_ns (M,)
    (sorted) with quaternions quat (M, 4) x, y, z, w; NaN where the body has no data (see
    the module doc: slerp between samples at most max_gap periods apart, else the nearest
    sample within half a period, else missing)."""
    t = np.asarray(t_ns, dtype=np.int64)
    out = np.full((len(t), 3, 3), np.nan)
    s = np.asarray(sample_ns, dtype=np.int64)
    if len(s) == 0:
        return out
    period = float(np.median(np.diff(s))) if len(s) > 1 else np.inf
    q = np.asarray(quat, dtype=np.float64)
    ia = np.searchsorted(s, t, side="right") - 1                        # last sample <= t
    ib = np.searchsorted(s, t, side="left")                             # first sample >= t
    before, after = ia >= 0, ib < len(s)
    a, b = np.clip(ia, 0, len(s) - 1), np.clip(ib, 0, len(s) - 1)
    both = before & after & ((s[b] - s[a]) <= max_gap * period)
    da = np.where(before, t - s[a], np.iinfo(np.int64).max)
    db = np.where(after, s[b] - t, np.iinfo(np.int64).max)
    near = np.where(db < da, b, a)
    single = ~both & (np.minimum(da, db) <= period / 2)
    if both.any():
        Ra, Rb = Rotation.from_quat(q[a[both]]), Rotation.from_quat(q[b[both]])
        span = (s[b[both]] - s[a[both]]).astype(np.float64)
        f = np.divide((t[both] - s[a[both]]).astype(np.float64), span,
                      out=np.zeros(len(span)), where=span > 0)
        out[both] = (Ra * Rotation.from_rotvec((Ra.inv() * Rb).as_rotvec() * f[:, None])).as_matrix()
    if single.any():
        out[single] = Rotation.from_quat(q[near[single]]).as_matrix()
    return out


def imu_keypoints(rig: Rig, world_R_root: np.ndarray, imu_R: dict[str, np.ndarray],
                  root_p_cabin: np.ndarray) -> np.ndarray:
    """(N, K, 3) keypoints in the root frame, NaN where missing.

    world_R_root : (N, 3, 3) truth orientation of the machine's root link;
    imu_R        : body -> (N, 3, 3) world_R_body of the IMUs (NaN where missing);
    root_p_cabin : (N, 3) truth cabin pin in the root frame (the §2.4.3 base alignment).
    """
    fits = joint_fits(rig)
    chain = [np.asarray(world_R_root, dtype=np.float64)] + [imu_R[b] for b in IMU_BODIES]
    angles = np.stack([f.angle(np.einsum("nji,njk->nik", chain[i], chain[i + 1]))
                       for i, f in enumerate(fits)], axis=1)                   # (N, 4)
    ok = np.cumprod(np.isfinite(angles), axis=1).astype(bool)                 # joint i and all before
    q = {name: np.nan_to_num(angles[:, i]) for i, name in enumerate(rig.drive)}
    q.update({k: np.full(len(angles), v) for k, v in rig.fixed.items()})
    kp = rig.keypoint_positions(q)                                            # root frame (base I)
    kp = kp - kp[:, CABIN:CABIN + 1] + np.asarray(root_p_cabin, dtype=np.float64)[:, None]
    dep = depends(rig)
    for k, d in enumerate(dep):
        if d >= 0:
            kp[~ok[:, d], k] = np.nan
    return kp


# -- adapter: a log -> /pose_imu/keypoints ------------------------------------------------------
def _rig(reader, machine: str) -> Rig:
    from cbtools.errors import BadInput
    from cbtools.pose import constants as C
    from cbtools.sim.excavator import make_rig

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
    from cbtools.errors import BadInput
    from cbtools.log.frame import read_frame
    from cbtools.pose import messages as M
    from cbtools.pose.tftree import QUATERNION_TOLERANCE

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
    from cbtools.errors import BadInput
    from cbtools.pose import constants as C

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
        from cbtools.pose import constants as C
        from cbtools.pose import messages as M
        from cbtools.pose.estimates import keypoints3d_estimate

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
    from cbtools.errors import BadInput
    from cbtools.pose import constants as C
    from cbtools.pose import messages as M
    from cbtools.pose.estimates import read_keypoints
    from cbtools.pose.tftree import TfTree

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
    from cbtools.pose import constants as C

    runs = np.zeros(len(times), dtype=np.int64)
    if C.TOPIC_CAPTURE in reader.topics():
        by_t = {m.log_time_ns: int(m.msg.run) for m in reader.messages(C.TOPIC_CAPTURE)}
        runs = np.array([by_t.get(int(t), 0) for t in times], dtype=np.int64)
    return runs
