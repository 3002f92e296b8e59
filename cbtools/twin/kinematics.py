"""Forward and inverse kinematics of the twin robots, numpy only, read from the URDFs in
cbtools/sim/robots (checked against pybullet in tests/twin/test_kinematics.py).

Joint vectors here are in frame-slot order A1..A6, E1 (rad, m); the chain order of the
URDF (E1 first on kr120_e1) is handled inside.
"""
from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from cbtools.sim import robots
from cbtools.twin.constants import FRAME_JOINTS, N_SLOTS, ROBOT_URDF


def _origin(el) -> np.ndarray:
    T = np.eye(4)
    if el is not None:
        xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
        T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()   # URDF: fixed-axis roll, pitch, yaw
        T[:3, 3] = xyz
    return T


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: R = I + sin(a) K + (1 - cos(a)) K^2 for the unit axis' cross matrix K."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector of R (small-angle safe; used for IK errors, |angle| < pi)."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    a = np.arccos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if a < 1e-6:
        return 0.5 * v
    if a > np.pi - 1e-4:
        return Rotation.from_matrix(R).as_rotvec()
    return a / (2.0 * np.sin(a)) * v


@dataclass(frozen=True)
class _Joint:
    origin: np.ndarray   # (4, 4) parent_T_joint
    axis: np.ndarray     # (3,) unit, joint frame
    kind: str            # fixed | revolute | prismatic
    slot: int            # index into the 7 frame slots, -1 for fixed


class Chain:
    """Serial chain root -> tool0 of robot ``robot`` ('kr120' rides on E1, 'kr5' does not)."""

    def __init__(self, robot: str) -> None:
        self.robot = robot
        urdf = ROBOT_URDF.get(robot, robot)
        root = ET.parse(robots.urdf_path(urdf)).getroot()
        by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
        chain, link = [], robots.TOOL_LINK
        while link in by_child:
            j = by_child[link]
            chain.append(j)
            link = j.find("parent").get("link")
        self.joints: list[_Joint] = []
        for j in reversed(chain):
            kind = j.get("type")
            ax = j.find("axis")
            axis = np.array([float(v) for v in (ax.get("xyz") if ax is not None else "1 0 0").split()])
            slot = FRAME_JOINTS.index(j.get("name")) if kind in ("revolute", "prismatic") else -1
            self.joints.append(_Joint(_origin(j.find("origin")), axis / np.linalg.norm(axis), kind, slot))
        self.names = tuple(n for n in FRAME_JOINTS if n in robots.joint_names(urdf))
        lo, hi, vmax = robots.joint_limits(urdf)
        chain_names = robots.joint_names(urdf)
        self.lower = np.zeros(N_SLOTS)
        self.upper = np.zeros(N_SLOTS)
        self.vmax = np.zeros(N_SLOTS)
        for i, n in enumerate(chain_names):
            s = FRAME_JOINTS.index(n)
            self.lower[s], self.upper[s], self.vmax[s] = lo[i], hi[i], vmax[i]
        self.home = np.zeros(N_SLOTS)
        for n, v in zip(chain_names, robots.home_position(urdf)):
            self.home[FRAME_JOINTS.index(n)] = v
        if "E1" in chain_names:                   # park the carriage a tenth along the track
            self.home[6] = self.lower[6] + 0.1 * (self.upper[6] - self.lower[6])

    @property
    def slots(self) -> list[int]:
        """Frame slots this robot uses (kr5: A1..A6 only)."""
        return [FRAME_JOINTS.index(n) for n in self.names]

    def fk(self, q: np.ndarray) -> np.ndarray:
        """q : (N, 7) or (7,) -> (N, 4, 4) / (4, 4) root_T_tool0."""
        q = np.asarray(q, dtype=np.float64)
        if q.ndim == 1:
            return self._frames(q)[-1]
        T = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
        for j in self.joints:
            T = T @ j.origin
            if j.kind == "revolute":
                R = Rotation.from_rotvec(q[:, j.slot, None] * j.axis).as_matrix()
                M = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
                M[:, :3, :3] = R
                T = T @ M
            elif j.kind == "prismatic":
                M = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
                M[:, :3, 3] = q[:, j.slot, None] * j.axis
                T = T @ M
        return T

    def _frames(self, q: np.ndarray) -> list[np.ndarray]:
        """(7,) -> root_T_frame after each URDF joint (the last is tool0)."""
        T = np.eye(4)
        out = []
        for j in self.joints:
            T = T @ j.origin
            if j.kind == "revolute":
                M = np.eye(4); M[:3, :3] = _rot(j.axis, q[j.slot])
                T = T @ M
            elif j.kind == "prismatic":
                M = np.eye(4); M[:3, 3] = q[j.slot] * j.axis
                T = T @ M
            out.append(T)
        return out

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """(7,) -> (K, 3): root, every joint's origin, then tool0, in the root frame (a stick arm)."""
        return np.array([np.zeros(3)] + [T[:3, 3] for T in self._frames(np.asarray(q, float))])

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """(N, 7) -> (N, 3) tool0 position in the root frame, m."""
        return self.fk(np.atleast_2d(q))[:, :3, 3]

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, 7) of tool0 in the root frame; zero columns for unused slots.

        A joint's own rotation leaves its axis and origin fixed, so both can be read from
        the frame after the joint: z = R_i axis_i, o = p_i.
        """
        frames = self._frames(np.asarray(q, dtype=np.float64))
        p = frames[-1][:3, 3]
        J = np.zeros((6, N_SLOTS))
        for j, T in zip(self.joints, frames):
            z = T[:3, :3] @ j.axis
            if j.kind == "revolute":
                J[:3, j.slot] = np.cross(z, p - T[:3, 3])    # v = z x (p_ee - o)
                J[3:, j.slot] = z
            elif j.kind == "prismatic":
                J[:3, j.slot] = z
        return J

    def ik(self, target: np.ndarray, seed: np.ndarray, *, iters: int = 100, tol: float = 1e-6,
           damping: float = 1e-3, lock_e1: bool = True) -> tuple[np.ndarray, float]:
        """Damped least squares to root_T_tool0 ``target`` (4, 4). Returns (q (7,), |position error| m)."""
        q = np.array(seed, dtype=np.float64)
        use = [s for s in self.slots if not (lock_e1 and s == 6)]
        for _ in range(iters):
            T = self.fk(q)
            dp = target[:3, 3] - T[:3, 3]
            dr = _rotvec(target[:3, :3] @ T[:3, :3].T)
            e = np.concatenate([dp, dr])
            if np.linalg.norm(dp) < tol and np.linalg.norm(dr) < tol:
                break
            J = self.jacobian(q)[:, use]
            dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), e)
            q[use] = np.clip(q[use] + dq, self.lower[use], self.upper[use])
        return q, float(np.linalg.norm(target[:3, 3] - self.fk(q)[:3, 3]))


@functools.cache
def chain(robot: str) -> Chain:
    return Chain(robot)


def slerp_poses(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """n poses (n, 4, 4) from a to b: straight line in position, slerp in orientation."""
    s = np.linspace(0.0, 1.0, n)
    rots = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]])))(s)
    out = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    out[:, :3, :3] = rots.as_matrix()
    out[:, :3, 3] = a[:3, 3] + s[:, None] * (b[:3, 3] - a[:3, 3])
    return out
