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
