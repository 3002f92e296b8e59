"""The project's robot descriptions (URDF files written from public datasheets).

`urdf_path`, `joint_names` and `joint_limits` read the URDF text with the standard library
only, so importing this module never pulls in pybullet or torch.

Robots: ``kr120`` (KUKA KR 120 R2700-class), ``kr120_e1`` (the same arm on an E1 linear
track, 7 joints E1, A1..A6 in chain order), ``kr5`` (KUKA KR 5 arc-class). Every robot's
tool (mounting flange) frame is the link ``tool0``.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput

ROBOT_DIR = Path(__file__).resolve().parent / "robots"
ROBOTS = ("kr120", "kr120_e1", "kr5")
TOOL_LINK = "tool0"


@dataclass(frozen=True)
class JointInfo:
    name: str
    kind: str
    """URDF joint type: 'revolute' or 'prismatic'."""
    lower: float
    """rad (revolute) or m (prismatic)."""
    upper: float
    max_velocity: float
    """rad/s or m/s."""


def urdf_path(name: str) -> Path:
    """Path of the URDF file of robot `name` (one of ROBOTS)."""
    if name not in ROBOTS:
        raise BadInput(f"unknown robot '{name}'; known robots: {', '.join(ROBOTS)}")
    return ROBOT_DIR / f"{name}.urdf"


@functools.cache
def joints(name: str) -> tuple[JointInfo, ...]:
    """The movable joints of robot `name` in chain order (root to tool0)."""
    root = ET.parse(urdf_path(name)).getroot()
    by_child = {}
    for j in root.findall("joint"):
        parent = j.find("parent").get("link")
        child = j.find("child").get("link")
        by_child[child] = (parent, j)
    chain = []
    link = TOOL_LINK
    while link in by_child:
        parent, j = by_child[link]
        if j.get("type") in ("revolute", "prismatic"):
            lim = j.find("limit")
            chain.append(JointInfo(j.get("name"), j.get("type"), float(lim.get("lower")),
                                   float(lim.get("upper")), float(lim.get("velocity"))))
        link = parent
    return tuple(reversed(chain))


def joint_names(name: str) -> list[str]:
    """Movable joint names in chain order: ['A1', ..., 'A6'] (kr120_e1: ['E1', 'A1', ..., 'A6'])."""
    return [j.name for j in joints(name)]


def joint_limits(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, max_velocity), each (n_joints,) in chain order; rad, rad/s (E1: m, m/s)."""
    js = joints(name)
    return (np.array([j.lower for j in js]), np.array([j.upper for j in js]),
            np.array([j.max_velocity for j in js]))


@functools.cache
def reach(name: str) -> float:
    """An upper bound of the distance from the base origin to tool0, m: the lengths of every
    joint offset from the root to tool0, plus the longest travel of each prismatic joint."""
    root = ET.parse(urdf_path(name)).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    total, link = 0.0, TOOL_LINK
    while link in by_child:
        j = by_child[link]
        o = j.find("origin")
        if o is not None and o.get("xyz"):
            total += float(np.linalg.norm([float(v) for v in o.get("xyz").split()]))
        if j.get("type") == "prismatic":
            lim = j.find("limit")
            total += max(abs(float(lim.get("lower"))), abs(float(lim.get("upper"))))
        link = j.find("parent").get("link")
    return total


def max_reach() -> tuple[str, float]:
    """The robot of ROBOTS that reaches farthest, and its `reach` (m)."""
    return max(((r, reach(r)) for r in ROBOTS), key=lambda rr: rr[1])


def home_position(name: str) -> np.ndarray:
    """KUKA home (A1..A6 = 0, -90, 90, 0, 0, 0 deg; E1 = 0), (n_joints,) rad."""
    home = {"A2": -np.pi / 2, "A3": np.pi / 2}
    return np.array([home.get(n, 0.0) for n in joint_names(name)])
