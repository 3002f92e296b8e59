"""Batched inverse kinematics on the project's URDFs (pytorch-kinematics), limits respected.

`IKSolver.solve` turns tool0 poses (N, 7) into joint positions (N, dof) by damped least
squares on pytorch-kinematics' batched Jacobian, projected onto the joint limits after every
step. To keep one arm configuration along a trajectory, keyframes are solved in order (each
from the previous keyframe's answer) and the whole trajectory is then refined in one batch
from the keyframes interpolated in joint space. Waypoints whose pose error stays above the
tolerance are *reported* unreachable (`IKResult.reachable`), never silently kept.

Unreachable waypoints cost little: one farther from the base than the robot's reach
(`robots.reach`, an upper bound, so no reachable waypoint is ever refused) gets only
`SHORT_ITERS` steps (the arm stretched towards it: `IKResult.out_of_reach`); one within reach
that the batch leaves above the tolerance is polished longer, but given up on once its error
stalls (`STALL_WINDOW`): reported unreachable as not converged.

Poses are tool0 in the robot's base frame, [x, y, z, qx, qy, qz, qw]; joints in chain order
(`cbtools.sim.robots.joint_names`), rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cbtools.sim import robots

SHORT_ITERS = 5
"""Steps spent on a waypoint beyond the robot's reach (no answer can be within tolerance)."""
STALL_WINDOW = 10
"""The polish gives a waypoint up when, over this many steps, its error (in tolerances) is still
above STALL_FLOOR and fell by less than STALL_GAIN of itself: at that rate it could not reach
the tolerance within the polish's 8 x iters steps anyway."""
STALL_FLOOR = 10.0
STALL_GAIN = 0.1


@dataclass(frozen=True)
class IKConfig:
    """Parameters of the IK solver."""

    robot: str = "kr120"
    """Robot description (cbtools.sim.robots.ROBOTS)."""
    pos_tol: float = 5e-4
    """Largest position error of a reachable waypoint, m."""
    rot_tol_deg: float = 0.1
    """Largest orientation error of a reachable waypoint, deg."""
    iters: int = 25
    """Damped-least-squares iterations of the batch refinement."""
    keyframe_every: int = 25
    """Waypoints between keyframes that are solved in sequence."""
    damping: float = 0.02
    """Damping of the least-squares step (lambda), m / rad."""

    def __post_init__(self):
        from cbtools.lfd.checks import number

        robots.urdf_path(self.robot)
        number("pos_tol", self.pos_tol, 0, 1, lo_open=True, unit="m")
        number("rot_tol_deg", self.rot_tol_deg, 0, 180, lo_open=True, unit="deg")
        number("iters", self.iters, 1, 10_000, integer=True)
        number("keyframe_every", self.keyframe_every, 1, 1_000_000, integer=True)
        number("damping", self.damping, 0, 10, lo_open=True)


@dataclass
class IKResult:
    q: np.ndarray
    """(N, dof) joint positions, rad (E1: m), inside the joint limits."""
    reachable: np.ndarray
    """(N,) bool: the pose error is within tolerance."""
    pos_err: np.ndarray
    """(N,) position error, m."""
    rot_err_deg: np.ndarray
    """(N,) orientation error, deg."""
    joint_names: list[str] = field(default_factory=list)
    out_of_reach: np.ndarray | None = None
    """(N,) bool: farther from the base than the robot reaches (so unreachable); None: none."""

    @property
    def unreachable_indices(self) -> np.ndarray:
        return np.flatnonzero(~self.reachable)


def _quat_wxyz(m):
    import pytorch_kinematics.transforms as T
    return T.matrix_to_quaternion(m)


def _rot_error(q_target, q_now):
    """Rotation vector (.., 3) taking q_now to q_target (both wxyz, unit)."""
    import torch
    w1, v1 = q_now[..., :1], q_now[..., 1:]
    w2, v2 = q_target[..., :1], q_target[..., 1:]
    # q_err = q_target * conj(q_now)
    w = w2 * w1 + (v2 * v1).sum(-1, keepdim=True)
    v = w1 * v2 - w2 * v1 - torch.cross(v2, v1, dim=-1)
    sign = torch.where(w < 0, -1.0, 1.0).to(w.dtype)
    w, v = w * sign, v * sign
    nv = v.norm(dim=-1, keepdim=True)
    angle = 2 * torch.atan2(nv, w)
    return torch.where(nv > 1e-12, v / nv.clamp_min(1e-12) * angle, 2 * v)


class IKSolver:
    """Damped-least-squares IK for one robot, batched over waypoints (and trajectories)."""

    def __init__(self, cfg: IKConfig = IKConfig()):
        import pytorch_kinematics as pk
        import torch

        self.cfg = cfg
        self.torch = torch
        self.chain = pk.build_serial_chain_from_urdf(robots.urdf_path(cfg.robot).read_bytes(),
                                                     robots.TOOL_LINK).to(dtype=torch.float64)
        self.joint_names = robots.joint_names(cfg.robot)
        lo, hi, self.vmax = robots.joint_limits(cfg.robot)
        self.lo, self.hi = torch.tensor(lo), torch.tensor(hi)
        self.home = robots.home_position(cfg.robot)
        self.reach = robots.reach(cfg.robot)
        """Upper bound of tool0's distance from the base origin, m."""
        self.work = 0
        """Waypoint-steps (one waypoint, one DLS step) of the last `solve`."""
        self.tcp_z = 0.0
        """Solve for the point this far along tool0's z (m) instead of tool0 (``solve(tcp_z=)``)."""

    # -- kinematics -------------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """tool0 poses (N, 7) of joint positions (N, dof)."""
        torch = self.torch
        m = self.chain.forward_kinematics(torch.as_tensor(np.atleast_2d(q), dtype=torch.float64)).get_matrix()
        qw = _quat_wxyz(m[:, :3, :3])
        return np.c_[m[:, :3, 3].numpy(), qw[:, 1:].numpy(), qw[:, :1].numpy()]

    def _target(self, poses: np.ndarray):
        torch = self.torch
        p = torch.tensor(np.ascontiguousarray(poses[..., :3]), dtype=torch.float64)
        q = torch.tensor(np.concatenate([poses[..., 6:7], poses[..., 3:6]], -1), dtype=torch.float64)
        return p, q / q.norm(dim=-1, keepdim=True)

    def _iterate(self, q, p_t, q_t, iters: int, position_only: bool = False, stall: bool = False):
        """Up to `iters` projected DLS steps on flat batches q (B, dof) towards (p_t, q_t);
        waypoints already within a tenth of the tolerance stop iterating (active set).
        ``position_only``: the 3 position rows of the Jacobian only (the orientation is
        whatever the minimum-norm joint step leaves, from the configuration it starts at).
        ``stall``: waypoints whose error stalls far above the tolerance stop too (STALL_*)."""
        torch = self.torch
        lam2 = self.cfg.damping ** 2
        rows = 3 if position_only else 6
        eye = torch.eye(rows, dtype=q.dtype)
        d = self.tcp_z
        q = q.clone()
        if len(q) == 0:
            return q
        active = torch.arange(len(q))
        tol_p, tol_r = 0.1 * self.cfg.pos_tol, 0.1 * np.radians(self.cfg.rot_tol_deg)
        if stall:
            before = torch.full((len(q),), float("inf"), dtype=q.dtype)
        for it in range(iters):
            self.work += len(active)
            qa = q[active]
            J, m = self.chain.jacobian(qa, ret_eef_pose=True)
            pos = m[:, :3, 3]
            if d:   # the point d along tool z: v = v0 + w x (d z)
                r = d * m[:, :3, 2]
                pos = pos + r
                J = torch.cat([J[:, :3] - torch.cross(r.unsqueeze(-1).expand(-1, -1, J.shape[-1]), J[:, 3:], dim=1),
                               J[:, 3:]], 1)
            e = torch.cat([p_t[active] - pos, _rot_error(q_t[active], _quat_wxyz(m[:, :3, :3]))], -1)
            done = (e[:, :3].norm(dim=-1) < tol_p) & ((e[:, 3:].norm(dim=-1) < tol_r) | position_only)
            if stall and it % STALL_WINDOW == 0:   # error in tolerances (10x the stop's)
                now = e[:, :3].norm(dim=-1) / (10 * tol_p)
                if not position_only:
                    now = torch.maximum(now, e[:, 3:].norm(dim=-1) / (10 * tol_r))
                done |= (now > STALL_FLOOR) & (now > (1 - STALL_GAIN) * before[active])
                before[active] = now
            J, e = J[:, :rows], e[:, :rows]
            # dq = J^T (J J^T + lambda^2 I)^-1 e
            jjt = J @ J.transpose(1, 2) + lam2 * eye
            dq = (J.transpose(1, 2) @ torch.linalg.solve(jjt, e.unsqueeze(-1))).squeeze(-1)
            dq[done] = 0.0
            q[active] = torch.minimum(torch.maximum(qa + dq, self.lo), self.hi)
            active = active[~done]
            if len(active) == 0:
                break
        return q

    def _errors(self, q, p_t, q_t):
        m = self.chain.forward_kinematics(q).get_matrix()
        pe = (p_t - m[:, :3, 3] - self.tcp_z * m[:, :3, 2]).norm(dim=-1)
        re = _rot_error(q_t, _quat_wxyz(m[:, :3, :3])).norm(dim=-1)
        return pe.numpy(), np.degrees(re.numpy())

    # -- seeds ------------------------------------------------------------------------------
    def _seeds(self, pose: np.ndarray, n_random: int = 48, rng=None) -> np.ndarray:
        """Candidate starting configurations for one pose: structured + random, (S, dof)."""
        rng = rng or np.random.default_rng(0)
        lo, hi = self.lo.numpy(), self.hi.numpy()
        names = self.joint_names
        base = self.home.copy()
        if "E1" in names:
            base[names.index("E1")] = float(np.clip(pose[0] - 1.2, lo[0], hi[0]))
        a1 = names.index("A1")
        base[a1] = -np.arctan2(pose[1], pose[0])          # A1 turns about -z
        seeds = []
        for a2 in (-100.0, -70.0, -40.0):
            for a3 in (40.0, 90.0, 130.0):
                for a5 in (-60.0, 60.0):
                    s = base.copy()
                    s[a1 + 1], s[a1 + 2], s[a1 + 4] = np.radians([a2, a3, a5])
                    seeds.append(s)
        rand = rng.uniform(lo, hi, size=(n_random, len(lo)))
        rand[:, a1] = base[a1] + rng.normal(0, 0.3, n_random)
        rand[:, a1 + 3] = rng.normal(0, 0.5, n_random)
        rand[:, a1 + 5] = rng.normal(0, 0.5, n_random)
        return np.clip(np.vstack(seeds + [rand]), lo, hi)

    def _first(self, poses: np.ndarray, q0: np.ndarray | None) -> np.ndarray:
        """Solve the first waypoint of each trajectory (B, 7) -> (B, dof): multistart (all
        trajectories' seeds in one batch), keeping the converged answer nearest the preferred
        (home-like, unflipped wrist) configuration."""
        torch = self.torch
        seeds = [self._seeds(pose) if q0 is None else np.atleast_2d(q0[b]) for b, pose in enumerate(poses)]
        owner = np.concatenate([np.full(len(sd), b) for b, sd in enumerate(seeds)])
        p_t, q_t = self._target(poses[owner])
        q = self._iterate(torch.as_tensor(np.vstack(seeds)), p_t, q_t, 40)
        pe, re = self._errors(q, p_t, q_t)
        ok = (pe < self.cfg.pos_tol) & (re < self.cfg.rot_tol_deg)
        qn = q.numpy()
        weight = np.ones(len(self.joint_names))
        weight[self.joint_names.index("A1")] = 0.2      # A1 follows the target's azimuth anyway
        if "E1" in self.joint_names:
            weight[self.joint_names.index("E1")] = 0.1
        cost = np.abs(qn - self.home) @ weight + 1e3 * ~ok + 1e2 * (pe + np.radians(re))
        return np.array([qn[owner == b][np.argmin(cost[owner == b])] for b in range(len(poses))])

    # -- trajectories -----------------------------------------------------------------------
    def solve(self, poses: np.ndarray, q0: np.ndarray | None = None,
              position_only: bool = False, tcp_z: float = 0.0) -> IKResult | list[IKResult]:
        """IK of one trajectory (N, 7), or of B trajectories of equal length (B, N, 7).

        q0 : optional (dof,) / (B, dof) configuration for the first waypoint's solve.
        position_only : the seed's GC (§3.5.2, "(x, y, z) triplets without end-effector's
        orientation information"): the first waypoint is solved with its full pose (the tile
        as the robot holds it at the start), every later one on position alone, each from the
        previous configuration; the orientation is left to the solver and a waypoint is
        reachable when its position is (``rot_err_deg`` still reports the difference from the
        given orientation).
        tcp_z : the poses are of the point tcp_z m along tool0's z (e.g. the gripped tile's
        centre, ``ceiling.GRIPPER_OFFSET``), not of tool0."""
        torch = self.torch
        poses = np.asarray(poses, float)
        if poses.ndim not in (2, 3) or poses.shape[-1] != 7 or poses.shape[-2] == 0:
            raise ValueError(f"poses must be (N, 7) or (B, N, 7) with N >= 1, got shape {poses.shape}")
        if not np.isfinite(poses).all() or (np.linalg.norm(poses[..., 3:], axis=-1) < 1e-6).any():
            raise ValueError("poses must be finite with quaternions that can be normalised")
        self.tcp_z = float(tcp_z)
        single = poses.ndim == 2
        P = poses[None] if single else poses
        B, N, _ = P.shape
        if q0 is not None:
            q0 = np.atleast_2d(q0)
        self.work = 0
        # beyond the reach bound (+ the tcp offset) no configuration comes within pos_tol
        beyond = np.linalg.norm(P[..., :3], axis=-1) > self.reach + abs(self.tcp_z) + self.cfg.pos_tol
        key = np.unique(np.r_[np.arange(0, N, self.cfg.keyframe_every), N - 1])
        qk = np.empty((B, len(key), len(self.joint_names)))
        qk[:, 0] = self._first(P[:, 0], q0)
        q = torch.as_tensor(qk[:, 0])
        for k in range(1, len(key)):      # keyframes in order, each from the previous answer
            if beyond[:, key[k]].all():   # out of reach: the previous answer stands
                qk[:, k] = q.numpy()
                continue
            p_t, q_t = self._target(P[:, key[k]])
            q = self._iterate(q, p_t, q_t, 12, position_only)
            qk[:, k] = q.numpy()
        # all waypoints from the keyframes interpolated in joint space, refined in one batch
        init = np.stack([np.stack([np.interp(np.arange(N), key, qk[b, :, j])
                                   for j in range(qk.shape[2])], -1) for b in range(B)])
        p_t, q_t = self._target(P.reshape(-1, 7))
        flat = torch.as_tensor(init.reshape(B * N, -1))
        far = beyond.reshape(-1)
        if position_only:   # the first waypoints keep their full-pose answer
            first = np.arange(B) * N
            rest = np.setdiff1d(np.arange(B * N), first)
            near, out = torch.as_tensor(rest[~far[rest]]), torch.as_tensor(rest[far[rest]])
            flat[near] = self._iterate(flat[near], p_t[near], q_t[near], self.cfg.iters, True)
            q = flat
        elif far.any():
            near, out = torch.as_tensor(np.flatnonzero(~far)), torch.as_tensor(np.flatnonzero(far))
            flat[near] = self._iterate(flat[near], p_t[near], q_t[near], self.cfg.iters)
            q = flat
        else:
            q = self._iterate(flat, p_t, q_t, self.cfg.iters)
        if far.any():   # a few steps: the arm stretched towards it (its error is reported)
            q[out] = self._iterate(q[out], p_t[out], q_t[out], SHORT_ITERS, position_only)
        pe, re = self._errors(q, p_t, q_t)
        ok_rot = np.ones(len(pe), bool) if position_only else re <= self.cfg.rot_tol_deg
        if position_only:
            ok_rot[np.arange(B) * N] = re[np.arange(B) * N] <= self.cfg.rot_tol_deg
        slow = np.flatnonzero(((pe > self.cfg.pos_tol) | ~ok_rot) & ~far)
        if len(slow):   # near a wrist singularity DLS converges slowly: polish those longer
            idx = torch.as_tensor(slow)
            q[idx] = self._iterate(q[idx], p_t[idx], q_t[idx], 8 * self.cfg.iters, position_only,
                                   stall=True)
            pe, re = self._errors(q, p_t, q_t)
            if not position_only:
                ok_rot = re <= self.cfg.rot_tol_deg
        qn = q.numpy().reshape(B, N, -1)
        pe, re = pe.reshape(B, N), re.reshape(B, N)
        ok = (pe <= self.cfg.pos_tol) & ok_rot.reshape(B, N) & ~beyond
        res = [IKResult(qn[b], ok[b], pe[b], re[b], list(self.joint_names), beyond[b]) for b in range(B)]
        return res[0] if single else res


def retime(q: np.ndarray, vmax: np.ndarray, scale: float = 0.8, min_dt: float = 1e-3) -> np.ndarray:
    """Sample times (N,) s for joint waypoints (N, dof) such that no joint moves faster than
    `scale` x its maximum velocity between waypoints. Steps are whole multiples of `min_dt`
    (rounded up), so round-off in q does not move the timestamps."""
    dq = np.abs(np.diff(q, axis=0))
    dt = np.ceil((dq / (scale * vmax)).max(axis=1) / min_dt - 1e-6) * min_dt
    return np.r_[0.0, np.cumsum(np.maximum(dt, min_dt))]


def max_joint_step(q: np.ndarray) -> float:
    """Largest change of any joint between consecutive waypoints (a configuration jump shows
    here), rad."""
    return float(np.abs(np.diff(q, axis=0)).max()) if len(q) > 1 else 0.0
