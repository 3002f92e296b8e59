"""Forward kinematics of a URDF tree, vectorised over time (numpy only).

The collection rig needs link poses at the IMU rate (hundreds of thousands of samples), so it
computes them here rather than stepping pybullet; tests check this against pybullet's own
``getLinkState`` to 1e-9.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Joint:
    name: str
    type: str            # revolute | continuous | prismatic | fixed
    parent: str
    child: str
    origin: np.ndarray   # (4, 4) parent_T_joint at q = 0
    axis: np.ndarray     # (3,) unit axis in the joint frame
    lower: float
    upper: float


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF rpy (fixed axes X, Y, Z) -> (3, 3) R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle(axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rodrigues: axis (3,), angles (T,) -> (T, 3, 3)."""
    k = axis / np.linalg.norm(axis)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    return np.eye(3)[None] + s * Kx[None] + (1 - c) * (Kx @ Kx)[None]


class UrdfTree:
    """Links and joints of one URDF, in a parent-before-child order."""

    def __init__(self, urdf: str | Path):
        self.path = Path(urdf)
        root = ET.parse(str(urdf)).getroot()
        self.name = root.get("name", "robot")
        self.links = [ln.get("name") for ln in root.findall("link")]
        joints = []
        for j in root.findall("joint"):
            o = j.find("origin")
            xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
            rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
            T = np.eye(4)
            T[:3, :3] = rpy_matrix(*rpy)
            T[:3, 3] = xyz
            a = j.find("axis")
            axis = np.array([float(v) for v in (a.get("xyz") if a is not None else "1 0 0").split()])
            lim = j.find("limit")
            lo = float(lim.get("lower", "-inf")) if lim is not None else -np.inf
            hi = float(lim.get("upper", "inf")) if lim is not None else np.inf
            joints.append(Joint(j.get("name"), j.get("type"), j.find("parent").get("link"),
                                j.find("child").get("link"), T, axis, lo, hi))
        children = {j.child for j in joints}
        roots = [ln for ln in self.links if ln not in children]
        if len(roots) != 1:
            raise ValueError(f"{urdf}: expected one root link, found {roots}")
        self.root = roots[0]
        # Breadth-first so every joint comes after the joint of its parent link.
        order, frontier = [], [self.root]
        while frontier:
            nxt = []
            for link in frontier:
                for j in joints:
                    if j.parent == link:
                        order.append(j)
                        nxt.append(j.child)
            frontier = nxt
        self.joints: list[Joint] = order
        self.movable = [j.name for j in order if j.type != "fixed"]

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"{self.name}: no joint '{name}'; it has {[j.name for j in self.joints]}")

    def fk(self, q: dict[str, np.ndarray], base: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Link poses world_T_link, each (T, 4, 4).

        q    : joint name -> angles (T,) in rad (m for prismatic); missing joints stay at 0.
        base : (4, 4) world_T_root, identity by default.
        """
        n = max((len(np.atleast_1d(v)) for v in q.values()), default=1)
        b = np.eye(4) if base is None else np.asarray(base, dtype=np.float64)
        out = {self.root: np.broadcast_to(b, (n, 4, 4)).copy()}
        for j in self.joints:
            motion = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
            if j.type in ("revolute", "continuous"):
                qj = np.broadcast_to(np.asarray(q.get(j.name, 0.0), dtype=np.float64), (n,))
                motion[:, :3, :3] = axis_angle(j.axis, qj)
            elif j.type == "prismatic":
                qj = np.broadcast_to(np.asarray(q.get(j.name, 0.0), dtype=np.float64), (n,))
                motion[:, :3, 3] = qj[:, None] * (j.axis / np.linalg.norm(j.axis))[None]
            # parent_T_child = origin @ motion(q)
            out[j.child] = out[j.parent] @ (j.origin[None] @ motion)
        return out
