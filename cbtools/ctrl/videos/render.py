"""Demonstration frames of the ceiling-tile cell (Fig 3.22) and the tile read back from a frame.

`Renderer` draws the cell in its own pybullet DIRECT client with the CPU TinyRenderer
(``ER_TINY_RENDERER``: deterministic, no GPU), shadows off, one fixed light. Visual-only boxes,
the same numbers as `cbtools.sim.ceiling`:

* the T-bar flanges of `CellSpec.bars()` light grey, drawn BAR_DRAWN_WIDTH (60 mm) wide instead
  of their 24 mm so that every grid line shows at 48 px (a 24 mm bar is a fifth of a pixel from
  the cameras, and most of them would fall between the pixel centres); the 2 mm webs of the
  realistic cell are not drawn;
* the site's ducts (`ceiling.SITE_DUCTS`) blue, the deck dark grey;
* the target cell marked green: a thin green square on the deck's underside over the target
  cell (one body, moved when the target changes; the scene is built once);
* the tile red, a 595 x 595 x 10 mm box at the given tile pose.

The robot is not drawn: the demonstrator (a person, or the scripted expert) is not the learner,
so neither is in the frames; the videos show what is being done to the tile, as in Liu et al.
2018's pushing videos without the arm (docs/ctrl.md).

Two fixed viewpoints (`VIEWS`, positions in metres, world frame, z up; the grid at
z = ceiling.GRID_Z = 2.2 m): ``iso`` looks obliquely up at the grid from below and to the side,
``bottom`` straight up from under the middle of the cells x 1..3. Both show every grid cell with
x in 1..3, y in -3..3 and the tile at every start the scene samplers draw (z 1.55-1.75 m),
checked by projection in tests/ctrl/test_render.py. The matrices come from
`cbtools.sim.camera` (`Pinhole`, `view_matrix`, `link_to_optical`), so `read_tile`
back-projects with the very K and pose that rendered the frame.

Images are uint8 (size, size, 3) RGB; poses (7,) [x, y, z, qx, qy, qz, qw], world frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Self

import numpy as np

from cbtools.sim import ceiling as C
from cbtools.sim.camera import (
    Pinhole,
    link_to_optical,
    look_at,
    pose_from_campose,
    view_matrix,
)

TILE_RGBA = (0.85, 0.08, 0.06, 1.0)
"""The tile: red."""
BAR_RGBA = (0.82, 0.82, 0.80, 1.0)
"""The T-bar flanges: light grey."""
DUCT_RGBA = (0.15, 0.30, 0.85, 1.0)
"""Ducts: blue."""
DECK_RGBA = (0.25, 0.25, 0.27, 1.0)
"""The deck's underside: dark grey."""
TARGET_RGBA = (0.10, 0.75, 0.15, 1.0)
"""The target cell's marker on the deck: green."""
BAR_DRAWN_WIDTH = 0.060
"""Width the flanges are drawn with, m (module docstring)."""
MARKER_SIDE = 0.56
"""Side of the green square over the target cell, m (inside the 0.6 m module)."""
MARKER_THICKNESS = 0.004
"""Thickness of the green square, m (it hangs just under the deck)."""
LIGHT = {"lightDirection": [0.3, -0.2, -1.0], "lightColor": [1.0, 1.0, 1.0],
         "lightAmbientCoeff": 0.6, "lightDiffuseCoeff": 0.4, "lightSpecularCoeff": 0.0,
         "shadow": 0}
"""The one fixed light of every frame (from below, where the cameras are; no shadows)."""


@dataclass(frozen=True)
class View:
    """A fixed camera: world_T_camera_link from the camPose (X, Y, Z, yaw, pitch, roll) layout
    of `cbtools.sim.camera` (m, rad; pitch < 0 looks up) and its vertical field of view."""

    name: str
    campose: tuple[float, float, float, float, float, float]
    vfov_deg: float

    def world_T_optical(self) -> np.ndarray:
        """(4, 4) pose of the camera's optical frame (z forward, x right, y down) in the world."""
        return link_to_optical(pose_from_campose(self.campose))

    def camera(self, size: int) -> Pinhole:
        """The pinhole pybullet renders with at `size` px (before any supersampling)."""
        return Pinhole(size, size, vfov_deg=self.vfov_deg, near=0.5, far=12.0)

    def K(self, size: int, supersample: int = 1) -> np.ndarray:
        """(3, 3) intrinsics of the delivered size x size frames, rendered at supersample x
        size px and box-filtered down (a rendered pixel i covers delivered (i + 0.5)/s - 0.5)."""
        k = self.camera(size * supersample).K.copy()
        k[:2, :2] /= supersample
        k[:2, 2] = (k[:2, 2] + 0.5) / supersample - 0.5
        return k


def _iso_campose() -> tuple[float, ...]:
    from cbtools.sim.camera import campose_from_pose

    return tuple(round(v, 6) for v in campose_from_pose(look_at(ISO_EYE, ISO_AT)))


ISO_EYE = (2.35, -3.93, -0.91)
"""Where the iso camera is, m (world): below the grid and off its -y end (chosen by a search for
the largest image of the cells x 1..3, y -3..3 and the starts, looking up 41 deg)."""
ISO_AT = (1.15, -0.71, 2.07)
"""The point the iso camera looks at, m (world); level camera, no roll."""


VIEWS: dict[str, View] = {
    # eye ISO_EYE (2.35, -3.93, -0.91) m looking at ISO_AT (1.15, -0.71, 2.07) m
    "iso": View("iso", _iso_campose(), 41.0),
    # eye (1.15, 0, -3.0) m, looking straight up (+z); image right = world -y, image down = world +x
    "bottom": View("bottom", (1.15, 0.0, -3.0, 0.0, -np.pi / 2, 0.0), 56.0),
}
"""The two fixed viewpoints of Fig 3.22 (names as in cbtools.ctrl.names.VIEWS)."""


def check_view(view: str) -> View:
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; expected one of {', '.join(VIEWS)}")
    return VIEWS[view]


def scene_cell(target: tuple[int, int], cell: str = "realistic") -> C.CellSpec:
    """The site (grid + SITE_DUCTS) with `target` as the target cell."""
    return C.site(tuple(int(v) for v in target), cell)


SUPERSAMPLE = 2
"""Frames are rendered at SUPERSAMPLE x size px and box-filtered down (anti-aliasing: the 24 mm
flanges and the tile's edges show as partial pixels instead of flickering in and out)."""


class Renderer:
    """Frames of the cell with the tile at a pose, from the fixed VIEWS; one pybullet DIRECT
    client, visual-only bodies built once (the target marker and the tile are moved)."""

    def __init__(self, size: int = 48, cell: str = "realistic"):
        from cbtools.sim.bullet import import_pybullet

        C.check_cell(cell)
        if int(size) < 8:
            raise ValueError(f"size {size} px is below 8 px")
        self.size, self.cell = int(size), cell
        pb = self.pb = import_pybullet()
        self.cid = pb.connect(pb.DIRECT)
        spec = scene_cell(C.DEMO_TARGETS[1], cell)
        for b in spec.bars():
            if b.name.startswith("web"):
                continue
            half = b.half_extents.copy()
            half[:2] = np.where(half[:2] < 0.05, BAR_DRAWN_WIDTH / 2, half[:2])   # the narrow side
            self._box(b.center, half, BAR_RGBA)
        for b in spec.obstacles:
            self._box(b.center, b.half_extents, DUCT_RGBA)
        deck = spec.deck()
        self._box(deck.center, deck.half_extents, DECK_RGBA)
        self._deck_z = float(deck.lo[2])
        self.marker = self._box((0.0, 0.0, 0.0), (MARKER_SIDE / 2, MARKER_SIDE / 2, MARKER_THICKNESS / 2),
                                TARGET_RGBA)
        self.tile = self._box((0.0, 0.0, 0.0), np.asarray(C.TILE_SIZE) / 2, TILE_RGBA)
        self._target = None
        self._hi = self.size * SUPERSAMPLE
        self._mats = {v: (view_matrix(VIEWS[v].world_T_optical()), VIEWS[v].camera(self._hi).gl_projection())
                      for v in VIEWS}

    def _box(self, center, half, rgba) -> int:
        pb = self.pb
        vs = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[float(h) for h in half], rgbaColor=list(rgba),
                                  specularColor=[0.0, 0.0, 0.0], physicsClientId=self.cid)
        return pb.createMultiBody(0.0, -1, vs, basePosition=[float(c) for c in center], physicsClientId=self.cid)

    def set_target(self, target: tuple[int, int]) -> None:
        """Move the green marker over grid cell (ix, iy)."""
        target = (int(target[0]), int(target[1]))
        if target != self._target:
            c = C.cell_center(*target)
            self.pb.resetBasePositionAndOrientation(
                self.marker, [float(c[0]), float(c[1]), self._deck_z - MARKER_THICKNESS / 2 - 0.001],
                [0.0, 0.0, 0.0, 1.0], physicsClientId=self.cid)
            self._target = target

    def render(self, tile_pose: np.ndarray, target: tuple[int, int], view: str = "iso") -> np.ndarray:
        """(size, size, 3) uint8 RGB of the tile at `tile_pose` (7,) with `target` marked."""
        check_view(view)
        p = np.asarray(tile_pose, float).reshape(7)
        q = p[3:7] / np.linalg.norm(p[3:7])
        self.set_target(target)
        pb = self.pb
        pb.resetBasePositionAndOrientation(self.tile, p[:3].tolist(), q.tolist(), physicsClientId=self.cid)
        vm, pm = self._mats[view]
        hi, s = self._hi, SUPERSAMPLE
        _, _, rgba, _, _ = pb.getCameraImage(hi, hi, vm, pm, renderer=pb.ER_TINY_RENDERER,
                                             flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=self.cid,
                                             **LIGHT)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(hi, hi, 4)[:, :, :3]
        if s == 1:
            return rgb.copy()
        # integer box filter: sum of s*s pixels, rounded half up
        acc = rgb.reshape(self.size, s, self.size, s, 3).astype(np.uint16).sum(axis=(1, 3))
        return ((acc + (s * s) // 2) // (s * s)).astype(np.uint8)

    def render_many(self, poses: np.ndarray, target: tuple[int, int], view: str = "iso") -> np.ndarray:
        """(N, size, size, 3) uint8: one frame per tile pose of `poses` (N, 7)."""
        poses = np.asarray(poses, float).reshape(-1, 7)
        out = np.empty((len(poses), self.size, self.size, 3), np.uint8)
        for i, p in enumerate(poses):
            out[i] = self.render(p, target, view)
        return out

    def close(self) -> None:
        if self.cid is not None:
            self.pb.disconnect(physicsClientId=self.cid)
            self.cid = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# -- reading the tile back ------------------------------------------------------------------
READ_Z = C.GRID_Z + C.TILE_SIZE[2] / 2
"""World z of the plane read_tile back-projects onto: the centre of a tile resting on the grid."""
MIN_WEIGHT_PX = 2.0
"""Below this much red weight (pixels' worth) there is no tile in the frame."""


def tile_weight(img: np.ndarray) -> np.ndarray:
    """(H, W) float in [0, 1]: how tile-red each pixel is (red dominant over green and blue)."""
    rgb = np.asarray(img, float)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    dominance = (r - np.maximum(g, b)) / np.maximum(r, 1.0)
    return np.clip((dominance - 0.35) / 0.35, 0.0, 1.0) * (r >= 60)


def project_world(points: np.ndarray, view: str, size: int) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) m -> (uv (N, 2) px, depth (N,) m) in `view`'s size x size frames."""
    v = check_view(view)
    T = np.linalg.inv(v.world_T_optical())
    pts = np.asarray(points, float).reshape(-1, 3)
    opt = pts @ T[:3, :3].T + T[:3, 3]
    h = opt @ v.K(size, SUPERSAMPLE).T
    return h[:, :2] / h[:, 2:3], opt[:, 2]


def back_project(uv: np.ndarray, view: str, size: int, z: float = READ_Z) -> np.ndarray:
    """Pixel (u, v) -> the world point (3,) on the horizontal plane at height `z` m it sees."""
    v = check_view(view)
    K, T = v.K(size, SUPERSAMPLE), v.world_T_optical()
    ray = T[:3, :3] @ (np.linalg.inv(K) @ np.array([uv[0], uv[1], 1.0]))
    s = (z - T[2, 3]) / ray[2]
    return T[:3, 3] + s * ray


def _raw_read(img: np.ndarray, view: str, size: int) -> tuple[np.ndarray, bool]:
    w = tile_weight(img)
    total = float(w.sum())
    if total < MIN_WEIGHT_PX:
        return np.full(2, np.nan), False
    vv, uu = np.mgrid[0:w.shape[0], 0:w.shape[1]]
    uv = np.array([(w * uu).sum() / total, (w * vv).sum() / total])
    return back_project(uv, view, size)[:2], True


@lru_cache(maxsize=512)
def _reference(target: tuple[int, int], view: str, size: int, cell: str) -> tuple[float, float]:
    """Calibration offset (true - read) of the renderer's own frame of the tile at rest in
    `target`, m."""
    spec = scene_cell(target, cell)
    with Renderer(size, cell) as r:
        img = r.render(spec.target_pose(), target, view)
    xy, found = _raw_read(img, view, size)
    if not found:
        raise ValueError(f"the tile at rest in cell {target} is not visible from view {view!r}")
    d = spec.target_center()[:2] - xy
    return float(d[0]), float(d[1])


def read_tile(img: np.ndarray, target: tuple[int, int], view: str, size: int,
              cell: str = "realistic") -> tuple[np.ndarray, bool]:
    """World xy (2,) m of the tile centre in a frame showing the tile at rest on the grid, and
    whether a tile was seen (at least MIN_WEIGHT_PX pixels' worth of red).

    The red-weighted centroid (px) is back-projected onto the plane z = READ_Z, then
    calibrated: moved by the difference between the true rest xy and the same read of the
    renderer's own frame of the tile at rest in `target` (cached per target, view, size,
    cell), which removes the bias of the centroid of a box seen in perspective."""
    img = np.asarray(img)
    if img.shape != (size, size, 3):
        raise ValueError(f"image of shape {img.shape}; expected ({size}, {size}, 3)")
    target = (int(target[0]), int(target[1]))
    xy, found = _raw_read(img, view, size)
    if not found:
        return xy, False
    return xy + np.array(_reference(target, view, int(size), cell)), True


def non_overlap_cm2(dx: float, dy: float) -> float:
    """Area (cm^2) of a 59.5 cm square tile shifted by (dx, dy) m that lies outside the target
    cell's tile square: S^2 - max(S - |dx|, 0) max(S - |dy|, 0), S = 59.5 cm. A 5 mm shift
    along one edge gives 0.5 x 59.5 = 29.75 cm^2."""
    s = C.TILE_SIZE[0] * 100.0
    ax, ay = abs(float(dx)) * 100.0, abs(float(dy)) * 100.0
    return float(s * s - max(s - ax, 0.0) * max(s - ay, 0.0))
