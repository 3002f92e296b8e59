"""The ceiling-tile cell as pure data: suspended T-bar grid, plenum, ducts, the tile.

Everything here is numpy only (no pybullet): the pybullet world (`cbtools.sim.ceiling_world`),
the scripted expert, the bounding-box collision check of `refine` and the success metric of
`evaluate` all read the same numbers from this module.

Frames and units: world frame, z up, metres; the robot's base_link sits at the world origin.
A pose is ``(7,)`` ``[x, y, z, qx, qy, qz, qw]`` (ROS quaternion order), batched as ``(N, 7)``.
The *tile pose* is the pose of the tile's centre; the tile's local z is its normal, its local
x/y run along its edges. Grid cell ``(ix, iy)`` has its centre at ``(MODULE*ix, MODULE*iy)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

MODULE = 0.600
"""Grid module (centre-to-centre spacing of the T-bars), m."""
FLANGE_WIDTH = 0.024
"""Width of a T-bar's visible flange, m (the tile rests on it)."""
FLANGE_THICKNESS = 0.006
"""Modelled thickness of the flange, m."""
GRID_Z = 2.200
"""World z of the top of the flanges (the installation plane), m."""
PLENUM_HEIGHT = 0.800
"""Height of the deck's underside above the installation plane, m."""
TILE_SIZE = (0.595, 0.595, 0.010)
"""Tile length, width, thickness, m."""
GRIPPER_OFFSET = 0.250
"""tool0 -> tile centre distance along tool0's z (suction frame 245 mm + half the tile), m."""
CLEAR_OPENING = MODULE - FLANGE_WIDTH
"""Clear width of one cell's opening between flange edges: 576 mm < 595 mm tile."""

# -- the realistic cell (issue 11, docs/lfd.md): inverted-T bars, arm and gripper checked ----
CELLS = ("realistic", "simple")
"""Cell models: 'realistic' (T-bars as inverted T's with their webs, every robot link and the
gripper collision-checked, the demonstrator's orientation drifting) and 'simple' (flanges
only, the tile alone checked, tremor only)."""
MAIN_TEE_HEIGHT = 0.038
"""Overall height of a main tee (flange bottom to bulb top), m: 1 1/2 in, the usual height of
15/16 in (24 mm) exposed-tee main runners."""
CROSS_TEE_HEIGHT = 0.032
"""Overall height of a cross tee, m: inside the 25-38 mm (1 to 1 1/2 in) range cross tees of
24 mm grids come in (issue 11); we take the middle."""
WEB_WIDTH = 0.002
"""Modelled web thickness, m (two layers of ~0.4 mm steel plus the fold; the bulb is not
modelled wider, since a 595 mm tile on a 600 mm module leaves 2.5 mm from the bar's centre)."""
GRIPPER_BOXES = (((0.0, 0.0, 0.1075), (0.12, 0.12, 0.215)), ((0.0, 0.0, 0.229), (0.40, 0.40, 0.028)))
"""The vacuum gripper between tool0 and the tile as boxes (centre, size) in tool0's frame, m:
a 120 mm column from the flange and a 400 x 400 mm suction plate ending 2 mm under the tile."""
ARM_CHECK = {"realistic": True, "simple": False}
"""Whether the robot's links and the gripper are collision-checked, per cell model."""
ROT_DRIFT_DEG = {"realistic": 3.0, "simple": 0.0}
"""Std of the demonstrator's slow orientation drift (deg) per cell model."""


def check_cell(cell: str) -> str:
    if cell not in CELLS:
        raise ValueError(f"cell must be one of {', '.join(CELLS)}, got {cell!r}")
    return cell


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the world frame."""

    name: str
    lo: tuple[float, float, float]
    """Minimum corner, m."""
    hi: tuple[float, float, float]
    """Maximum corner, m."""

    @property
    def center(self) -> np.ndarray:
        return (np.asarray(self.lo) + np.asarray(self.hi)) / 2

    @property
    def half_extents(self) -> np.ndarray:
        return (np.asarray(self.hi) - np.asarray(self.lo)) / 2

    def to_dict(self) -> dict:
        return {"name": self.name, "lo": list(self.lo), "hi": list(self.hi)}


def cell_center(ix: int, iy: int) -> np.ndarray:
    """Centre of cell (ix, iy) on the installation plane, (3,) m."""
    return np.array([MODULE * ix, MODULE * iy, GRID_Z])


def duct_over(ix: int, iy: int, name: str | None = None, bottom: float = 0.35,
              top: float = 0.75) -> Box:
    """A duct (box) filling the plenum over cell (ix, iy) between `bottom` and `top` m above
    the installation plane, stopping 20 mm short of the cell's grid lines."""
    c = cell_center(ix, iy)
    h = MODULE / 2 - 0.02
    return Box(name or f"duct_{ix}_{iy}", (c[0] - h, c[1] - h, GRID_Z + bottom),
               (c[0] + h, c[1] + h, GRID_Z + top))


@dataclass(frozen=True)
class CellSpec:
    """One installation scene: the grid, its plenum obstacles, and the target cell."""

    target: tuple[int, int] = (2, 0)
    """Target cell index (ix, iy)."""
    obstacles: tuple[Box, ...] = ()
    """Ducts and other plenum obstacles (world AABBs)."""
    cells_x: tuple[int, int] = (0, 5)
    """Inclusive range of cell indices the grid spans along x."""
    cells_y: tuple[int, int] = (-3, 3)
    """Inclusive range of cell indices the grid spans along y."""
    name: str = field(default="", compare=False)
    webs: bool = False
    """The T-bars are inverted T's: a web of WEB_WIDTH rises from each flange's centre to
    MAIN_TEE_HEIGHT (bars along x, the main runners) or CROSS_TEE_HEIGHT (bars along y)."""

    def __post_init__(self):
        ix, iy = self.target
        if not (self.cells_x[0] <= ix <= self.cells_x[1] and self.cells_y[0] <= iy <= self.cells_y[1]):
            raise ValueError(f"target cell {self.target} is outside the grid "
                             f"x {self.cells_x}, y {self.cells_y}")

    def with_target(self, ix: int, iy: int) -> CellSpec:
        return replace(self, target=(int(ix), int(iy)))

    # -- geometry ---------------------------------------------------------------------------
    def bars(self) -> tuple[Box, ...]:
        """The T-bar flanges, one box per grid line, spanning the whole grid."""
        x0, x1 = MODULE * (self.cells_x[0] - 0.5), MODULE * (self.cells_x[1] + 0.5)
        y0, y1 = MODULE * (self.cells_y[0] - 0.5), MODULE * (self.cells_y[1] + 0.5)
        z0, z1, w = GRID_Z - FLANGE_THICKNESS, GRID_Z, FLANGE_WIDTH / 2
        out = []
        for i in range(self.cells_x[0], self.cells_x[1] + 2):
            x = MODULE * (i - 0.5)
            out.append(Box(f"bar_x{i}", (x - w, y0 - w, z0), (x + w, y1 + w, z1)))
        for j in range(self.cells_y[0], self.cells_y[1] + 2):
            y = MODULE * (j - 0.5)
            out.append(Box(f"bar_y{j}", (x0 - w, y - w, z0), (x1 + w, y + w, z1)))
        if self.webs:
            ww = WEB_WIDTH / 2
            for i in range(self.cells_x[0], self.cells_x[1] + 2):      # cross tees, along y
                x = MODULE * (i - 0.5)
                out.append(Box(f"web_x{i}", (x - ww, y0 - w, z1), (x + ww, y1 + w, z0 + CROSS_TEE_HEIGHT)))
            for j in range(self.cells_y[0], self.cells_y[1] + 2):      # main tees, along x
                y = MODULE * (j - 0.5)
                out.append(Box(f"web_y{j}", (x0 - w, y - ww, z1), (x1 + w, y + ww, z0 + MAIN_TEE_HEIGHT)))
        return tuple(out)

    def deck(self) -> Box:
        """The structural deck closing the plenum above the grid."""
        x0, x1 = MODULE * (self.cells_x[0] - 0.5), MODULE * (self.cells_x[1] + 0.5)
        y0, y1 = MODULE * (self.cells_y[0] - 0.5), MODULE * (self.cells_y[1] + 0.5)
        z = GRID_Z + PLENUM_HEIGHT
        return Box("deck", (x0, y0, z), (x1, y1, z + 0.2))

    def boxes(self) -> tuple[Box, ...]:
        """Every collision box of the scene: flanges, obstacles, deck."""
        return self.bars() + tuple(self.obstacles) + (self.deck(),)

    def target_center(self) -> np.ndarray:
        """Centre of the tile resting in the target cell, (3,) m."""
        return cell_center(*self.target) + np.array([0.0, 0.0, TILE_SIZE[2] / 2])

    def target_pose(self) -> np.ndarray:
        """Pose of the tile resting in the target cell, (7,)."""
        return np.r_[self.target_center(), 0.0, 0.0, 0.0, 1.0]

    def opening(self) -> Box:
        """The target cell's clear opening between the flange edges (a slab through the grid)."""
        c = cell_center(*self.target)
        h = CLEAR_OPENING / 2
        return Box("opening", (c[0] - h, c[1] - h, GRID_Z - FLANGE_THICKNESS), (c[0] + h, c[1] + h, GRID_Z))

    def to_dict(self) -> dict:
        d = {"name": self.name, "target": list(self.target), "cells_x": list(self.cells_x),
             "cells_y": list(self.cells_y), "obstacles": [b.to_dict() for b in self.obstacles]}
        if self.webs:
            d["webs"] = True
        return d

    @classmethod
    def from_dict(cls, d: dict) -> CellSpec:
        obs = tuple(Box(o["name"], tuple(o["lo"]), tuple(o["hi"])) for o in d.get("obstacles", ()))
        return cls(target=tuple(d["target"]), obstacles=obs, cells_x=tuple(d.get("cells_x", (0, 5))),
                   cells_y=tuple(d.get("cells_y", (-3, 3))), name=d.get("name", ""),
                   webs=bool(d.get("webs", False)))


# -- the site used by the experiment ------------------------------------------------------
SITE_DUCTS = (duct_over(3, 2), duct_over(2, 3, bottom=0.30), duct_over(1, 3))
"""Ducts in the plenum of the experiment's ceiling (world AABBs)."""
DEMO_TARGETS = ((2, -1), (2, 0), (2, 1))
"""The three target cells that are demonstrated (phase 1)."""
NEW_TARGETS = ((3, 1), (3, -1), (2, 2), (3, -2), (3, 0), (1, 2), (2, -2), (1, -2), (2, -3), (1, -3))
"""Ten target cells never demonstrated (phase 2). Next to (3, 1), (2, 2) and (1, 2) runs a duct
that the demonstrated way of inserting would hit, so those need a refinement."""


def site(target: tuple[int, int], cell: str = "simple") -> CellSpec:
    """The experiment's ceiling (grid + SITE_DUCTS) with `target` as the target cell; `cell`
    'realistic' gives the T-bars their webs."""
    return CellSpec(target=tuple(target), obstacles=SITE_DUCTS, name=f"site_{target[0]}_{target[1]}",
                    webs=check_cell(cell) == "realistic")


# -- the tile -----------------------------------------------------------------------------
def _rotations(quat: np.ndarray) -> np.ndarray:
    """(..., 4) xyzw unit quaternions -> (..., 3, 3) rotation matrices."""
    q = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)


_CORNER_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


def tile_corners(pose: np.ndarray) -> np.ndarray:
    """Corners of the tile at `pose` (..., 7) -> (..., 8, 3) world m."""
    pose = np.asarray(pose, float)
    local = _CORNER_SIGNS * (np.asarray(TILE_SIZE) / 2)
    r = _rotations(pose[..., 3:7])
    return pose[..., None, :3] + np.einsum("...ij,kj->...ki", r, local)


def tile_aabb(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World AABB (lo, hi) of the tile at `pose` (..., 7), each (..., 3)."""
    c = tile_corners(pose)
    return c.min(axis=-2), c.max(axis=-2)


def tile_overlaps(poses: np.ndarray, boxes: tuple[Box, ...] | list[Box], margin: float = 0.0) -> np.ndarray:
    """Exact oriented-box test (separating axes) of the tile at each pose against each box.

    poses : (N, 7); boxes grown by `margin` m on every side. Returns (N, B) bool, True where
    the tile and the box intersect.
    """
    poses = np.atleast_2d(np.asarray(poses, float))
    if len(boxes) == 0:
        return np.zeros((len(poses), 0), bool)
    r = _rotations(poses[:, 3:7])                                     # (N,3,3) world_R_tile
    a = np.asarray(TILE_SIZE) / 2                                      # tile half extents
    bc = np.array([b.center for b in boxes])                          # (B,3)
    bh = np.array([b.half_extents for b in boxes]) + margin           # (B,3)
    d = bc[None, :, :] - poses[:, None, :3]                            # (N,B,3) centre offset
    tile_axes = np.swapaxes(r, 1, 2)                                   # rows = tile axes in world
    # candidate axes: 3 world, 3 tile, 9 cross products -> (N,15,3)
    world = np.broadcast_to(np.eye(3), (len(poses), 3, 3))
    cross = np.cross(world[:, :, None, :], tile_axes[:, None, :, :]).reshape(len(poses), 9, 3)
    axes = np.concatenate([world, tile_axes, cross], axis=1)
    norms = np.linalg.norm(axes, axis=-1, keepdims=True)
    axes = np.where(norms > 1e-9, axes / np.maximum(norms, 1e-12), 0.0)
    # projected radii: tile sum_k a_k |axis.t_k|, box sum_k h_k |axis_k|
    r_tile = np.abs(np.einsum("nlj,nkj->nlk", axes, tile_axes)) @ a    # (N,15)
    r_box = np.abs(axes) @ bh.T                                        # (N,15,B)
    dist = np.abs(np.einsum("nlj,nbj->nlb", axes, d))                  # (N,15,B)
    separated = dist > r_tile[:, :, None] + r_box
    valid = (norms[..., 0] > 1e-9)[:, :, None]
    return ~np.any(separated & valid, axis=1)


def _box_halfspaces(pose: np.ndarray) -> np.ndarray:
    """The tile at `pose` as 6 halfspaces [n, -n.c - h] (scipy's A x + b <= 0 form), (6, 4)."""
    r = _rotations(pose[3:7])
    half = np.asarray(TILE_SIZE) / 2
    rows = []
    for k in range(3):
        for s in (1.0, -1.0):
            n = s * r[:, k]
            rows.append(np.r_[n, -(n @ pose[:3]) - half[k]])
    return np.array(rows)


def non_overlap_volume(pose: np.ndarray, target_pose: np.ndarray) -> float:
    """Volume of the tile at `pose` lying outside the tile placed at `target_pose`, cm^3.

    Exact: the intersection of the two boxes is the convex polytope of their 12 halfspaces
    (scipy HalfspaceIntersection around its Chebyshev centre). A pure 5 mm shift along one
    edge gives 0.5 cm x 59.5 cm x 1 cm = 29.75 cm^3.
    """
    from scipy.optimize import linprog
    from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

    volume_cm3 = float(np.prod(TILE_SIZE)) * 1e6
    hs = np.vstack([_box_halfspaces(np.asarray(pose, float)), _box_halfspaces(np.asarray(target_pose, float))])
    # Chebyshev centre: max t s.t. A x + t |A| <= -b
    norm = np.linalg.norm(hs[:, :3], axis=1)
    res = linprog(np.r_[0, 0, 0, -1.0], A_ub=np.c_[hs[:, :3], norm], b_ub=-hs[:, 3],
                  bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if res.status != 0 or res.x[3] < 1e-7:
        return volume_cm3
    try:
        inter = HalfspaceIntersection(hs, res.x[:3])
        inside = ConvexHull(inter.intersections).volume * 1e6
    except QhullError:  # degenerate sliver: treat as no overlap
        return volume_cm3
    return float(max(volume_cm3 - inside, 0.0))


# -- the gripper: tool0 <-> tile ------------------------------------------------------------
def tile_from_tool(tool_poses: np.ndarray) -> np.ndarray:
    """Tile poses (N, 7) from tool0 poses (N, 7): the tile sits GRIPPER_OFFSET along tool z."""
    tool_poses = np.asarray(tool_poses, float)
    z = _rotations(tool_poses[..., 3:7])[..., :, 2]
    return np.concatenate([tool_poses[..., :3] + GRIPPER_OFFSET * z, tool_poses[..., 3:7]], -1)


def tool_from_tile(tile_poses: np.ndarray) -> np.ndarray:
    """tool0 poses (N, 7) that hold the tile at `tile_poses` (N, 7)."""
    tile_poses = np.asarray(tile_poses, float)
    z = _rotations(tile_poses[..., 3:7])[..., :, 2]
    return np.concatenate([tile_poses[..., :3] - GRIPPER_OFFSET * z, tile_poses[..., 3:7]], -1)


def max_tile_reach() -> tuple[str, float]:
    """The robot of `cbtools.sim.robots` that carries a tile farthest, and how far its centre
    can be from the robot's base (world origin), m: the robot's reach plus GRIPPER_OFFSET.
    Twice this is the widest span any one robot can carry a tile over."""
    from cbtools.sim import robots

    name, r = robots.max_reach()
    return name, r + GRIPPER_OFFSET


def in_landing_zone(cell: CellSpec, poses: np.ndarray, tilt_deg: float = 3.0, xy_tol: float = 0.015,
                    height: float = 0.035, below: float = 0.003) -> np.ndarray:
    """(N,) bool: the tile is being set down on the target cell's flanges (level within
    `tilt_deg`, centred within `xy_tol` m, its bottom less than `height` m above the plane
    and not more than `below` m under it).
    Touching the target's own flanges there is the placement, not a collision. With webs
    (`CellSpec.webs`) the zone reaches 10 mm above the main tees' webs: the tile slides down
    between them (2.5 mm of play a side) as it is set down."""
    poses = np.atleast_2d(np.asarray(poses, float))
    if cell.webs:
        height = max(height, MAIN_TEE_HEIGHT - FLANGE_THICKNESS + 0.010)
    normal_z = _rotations(poses[:, 3:7])[:, 2, 2]
    c = cell.target_center()
    near = np.linalg.norm(poses[:, :2] - c[:2], axis=1) <= xy_tol
    dz = poses[:, 2] - c[2]
    low = (dz <= height) & (dz >= -below)
    return (normal_z >= np.cos(np.radians(tilt_deg))) & near & low
