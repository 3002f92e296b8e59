"""Human-in-the-loop refinement (§3.5.3, Algorithm 4, Eq 3.20).

API (stable)
------------
check_collision(gc, boxes, trajectory=None, *, object_size=None, margin=0.0,
                landing=LandingZone(), tube=True) -> Collision
    boxes : (K, 2, 3) world AABBs [[lo], [hi]] (m), e.g. ``boxes_array(cell.boxes())``.
refine(gc, boxes, new_demo, trajectory=None, *, method="gco", epsilon=0.002, ...) -> Refinement
    new_demo : (N, 7) raw poses of one more demonstration for the new scene (the scripted
    expert's, or a user's log), starting where the robot is.
obb_aabb_overlap(poses, size, boxes, margin) -> (N, K) bool   separating-axis test
boxes_array(boxes) -> (K, 2, 3)                          from objects with .lo / .hi

Collision check: the cylinder (its sampled boundaries and directrix) against every box, and
the carried object as an oriented box at every trajectory pose, exact by separating axes
(15 axes for box-box), not the looser AABB of a tilted tile. Touching the installation plane
at the end, level and over the target, is the placement, not a collision.

Refinement: on collision the new demo (RDP + resampling, its key points kept) becomes the
phase reference, the other demos are DTW-warped onto it, all build G'' (Algorithm 4), and Eq 3.20's shift ratio
rho = n / |Gamma(1) D^m(1)| picks p_1 on the segment from D^m(1) towards Gamma(1), 1 / rho
metres from the new demo. The trajectory is then generated in G'' from p_1 by Algorithm 1
with g_t = D^m(t) (the new demo's point on each boundary) and the ratio eta of p_1 kept, so
it "stays close to the new demonstration data"; orientations are Eq 3.17's weighted average with weight
``new_demo_weight`` on the new demo (1: its own orientations). ``converge`` is off by
default here: the directrix of G'' mixes two ways of inserting, no place to drift to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.lfd import quat as Q
from cbtools.lfd.align.align import resample_demo, warp_onto
from cbtools.lfd.gc.gc import GC, build_gc, quat_to_matrix
from cbtools.lfd.reproduce.reproduce import eta_taper, orientations, positions


@dataclass(frozen=True)
class LandingZone:
    """Where contact with the installation plane is the placement (near the trajectory end)."""

    height: float = 0.035
    """The object's centre at most this far above the plane (m) and not below it."""
    below: float = 0.003
    """Tolerance below the plane (m)."""
    xy_tol: float = 0.015
    """Distance in the plane from the trajectory's end (m)."""
    tilt_deg: float = 3.0
    """Angle of the object's plane axis from the plane normal (deg)."""


def landing_for(cell) -> LandingZone:
    """The landing zone of `evaluate` (ceiling.in_landing_zone) for a CellSpec: with T-bar
    webs it reaches 10 mm above the main tees' webs."""
    from cbtools.sim import ceiling as C

    if getattr(cell, "webs", False):
        return LandingZone(height=max(LandingZone.height, C.MAIN_TEE_HEIGHT - C.FLANGE_THICKNESS + 0.010))
    return LandingZone()


@dataclass(frozen=True)
class Collision:
    collides: bool
    kind: str
    """'' (none), 'tube' (the cylinder enters a box) or 'object' (the carried object does)."""
    index: int
    """First trajectory pose (object) or cross-section (tube) in collision; -1 if none."""
    box: int
    """Index of the first box hit; -1 if none."""


@dataclass(frozen=True)
class Refinement:
    refined: bool
    """Whether a collision made Algorithm 4 add the demonstration."""
    gc: GC
    """G'' (or the input GC when nothing collided)."""
    trajectory: np.ndarray
    """(L, 7) the trajectory to execute."""
    rho: float
    """Eq 3.20 shift ratio (1/m); nan when not refined."""
    before: Collision
    after: Collision


def boxes_array(boxes) -> np.ndarray:
    """(K, 2, 3) from objects with ``lo``/``hi`` (e.g. cbtools.sim.ceiling.Box) or arrays."""
    if isinstance(boxes, np.ndarray):
        return boxes.reshape(-1, 2, 3).astype(float)
    return np.array([[b.lo, b.hi] if hasattr(b, "lo") else b for b in boxes], float).reshape(-1, 2, 3)


def obb_aabb_overlap(poses: np.ndarray, size, boxes: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Separating-axis test of a box of ``size`` (3,) centred at each pose (N, 7) against each
    AABB (K, 2, 3) grown by ``margin``; (N, K) True where they overlap."""
    poses = np.atleast_2d(np.asarray(poses, float))
    boxes = np.asarray(boxes, float)
    if len(boxes) == 0:
        return np.zeros((len(poses), 0), bool)
    q = Q.normalize(poses[:, 3:])
    x, y, z, w = q.T
    rot = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                    np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                    np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)
    half = np.asarray(size, float) / 2
    axes_obj = np.swapaxes(rot, 1, 2)  # (N, 3, 3) rows: the object's axes in the world
    world = np.broadcast_to(np.eye(3), axes_obj.shape)
    cross = np.cross(world[:, :, None, :], axes_obj[:, None, :, :]).reshape(len(poses), 9, 3)
    ax = np.concatenate([world, axes_obj, cross], axis=1)  # (N, 15, 3)
    norm = np.linalg.norm(ax, axis=-1, keepdims=True)
    valid = norm[..., 0] > 1e-9  # parallel edges give a zero cross product: no axis
    ax = np.where(valid[..., None], ax / np.maximum(norm, 1e-12), 0.0)
    centre = boxes.mean(axis=1)
    bh = (boxes[:, 1] - boxes[:, 0]) / 2 + margin
    r_obj = np.abs(np.einsum("nlj,nkj->nlk", ax, axes_obj)) @ half  # (N, 15)
    r_box = np.abs(ax) @ bh.T  # (N, 15, K)
    dist = np.abs(np.einsum("nlj,kj->nlk", ax, centre) - np.einsum("nlj,nj->nl", ax, poses[:, :3])[..., None])
    separated = (dist > r_obj[..., None] + r_box) & valid[..., None]
    return ~separated.any(axis=1)


def _landing(gc: GC, traj: np.ndarray, zone: LandingZone) -> np.ndarray:
    h = (traj[:, :3] - gc.plane_point) @ gc.plane_normal
    lateral = traj[:, :3] - traj[-1, :3]
    lateral -= np.outer(lateral @ gc.plane_normal, gc.plane_normal)
    axis = np.asarray(gc.params.plane_axis, float)
    up = np.array([quat_to_matrix(q) @ axis for q in traj[:, 3:]]) @ gc.plane_normal
    return ((h >= -zone.below) & (h <= zone.height) & (np.linalg.norm(lateral, axis=1) <= zone.xy_tol)
            & (np.abs(up) >= np.cos(np.radians(zone.tilt_deg))))


def check_collision(gc: GC, boxes, trajectory: np.ndarray | None = None, *,
                    object_size=None, margin: float = 0.0,
                    landing: LandingZone = LandingZone(), tube: bool = True) -> Collision:
    """Algorithm 4's isFoundCollision: the cylinder (if ``tube``), then the carried object."""
    b = boxes_array(boxes)
    lo, hi = b[:, 0] + 1e-9, b[:, 1] - 1e-9  # strictly inside: grazing a face is not entering
    pts = np.concatenate([gc.boundary(), gc.directrix[:, None]], axis=1)  # (n, A+1, 3)
    inside = np.all((pts[:, :, None] > lo) & (pts[:, :, None] < hi), axis=-1)  # (n, A+1, K)
    hit = inside.any(axis=1)
    if tube and hit.any():
        s, k = np.argwhere(hit)[0]
        return Collision(True, "tube", int(s), int(k))
    if trajectory is not None:
        traj = np.asarray(trajectory, float)
        size = gc.params.object_size if object_size is None else object_size
        ov = obb_aabb_overlap(traj, size, b, margin)
        ov[_landing(gc, traj, landing)] = False
        if ov.any():
            i, k = np.argwhere(ov)[0]
            return Collision(True, "object", int(i), int(k))
    return Collision(False, "", -1, -1)


def refine(gc: GC, boxes, new_demo: np.ndarray, trajectory: np.ndarray | None = None, *,
           method: str = "gco", epsilon: float = 0.002, rot_scale: float = 0.5,
           new_demo_weight: float = 1.0, margin: float = 0.0, converge: bool = False,
           landing: LandingZone = LandingZone()) -> Refinement:
    """Algorithm 4 on the (translated / adapted) GC and the trajectory it gave."""
    if not 0.0 <= new_demo_weight <= 1.0:
        raise ValueError(f"new_demo_weight must be in [0, 1], got {new_demo_weight}")
    before = check_collision(gc, boxes, trajectory, margin=margin, landing=landing)
    if not before.collides:
        traj = trajectory if trajectory is not None else np.hstack(
            [positions(gc, 0, 0.0, 0.0, converge), orientations(gc, 0, method)])
        return Refinement(False, gc, traj, float("nan"), before, before)
    if new_demo is None:
        raise ValueError(f"the trajectory collides ({before.kind}, box {before.box}); "
                         "Algorithm 4 needs one more demonstration for this scene")

    # The new demo sets the phase: resampled (its key points kept), the others DTW-warped
    # onto it, so G2 holds the new demo's geometry exactly and Algorithm 1 can follow it.
    d_m = resample_demo(new_demo, epsilon, gc.n, rot_scale=rot_scale, name="new demonstration",
                        q_ref=gc.mean_orientations[0])
    old = [warp_onto(d_m, d, rot_scale=rot_scale) for d in gc.demos]
    g2 = build_gc(np.stack(old + [d_m]), gc.params)
    m = len(g2.demos) - 1
    # Eq 3.20: rho = n / |Gamma(1) D^m(1)|; p_1 lies 1 / rho from D^m(1) towards Gamma(1).
    gap = g2.directrix[1] - d_m[1, :3]
    dist = float(np.linalg.norm(gap))
    rho = g2.n / dist if dist > 0 else float("inf")
    p1 = d_m[1, :3] + (gap / dist / rho if dist > 0 else 0.0)
    # Algorithm 1 from p_1 with g_t = D^m(t): the new demo's point is on every boundary
    # gamma(t) (the spline interpolates it), so keeping eta = |p_1 Gamma(1)| / |D^m(1) Gamma(1)|
    # keeps the trajectory 1 / rho-proportionally close to the new demo all the way.
    g1 = d_m[1, :3] - g2.directrix[1]
    eta = float(np.linalg.norm(p1 - g2.directrix[1]) / np.linalg.norm(g1)) if dist > 0 else 1.0
    w_t = eta_taper(g2, 1, converge)
    pos = g2.directrix[1:] + (eta * w_t)[:, None] * (d_m[1:, :3] - g2.directrix[1:])
    # Eq 3.17 with weights: the new demo's orientations count new_demo_weight of the total.
    q = g2.demos[..., 3:]
    w = np.full(len(q), (1.0 - new_demo_weight) / max(len(q) - 1, 1))
    w[m] = new_demo_weight
    table = Q.windowed_eigen_mean(q * np.sqrt(w)[:, None, None], g2.params.orientation_window)
    start = trajectory[0] if trajectory is not None else g2.demos[m, 0]
    ori = orientations(g2, 1, method, table)
    traj = np.vstack([np.r_[start[:3], ori[0]][None], np.hstack([pos, ori])])
    # G'' still holds the old demos that met the obstacle; what must be free is the motion.
    after = check_collision(g2, boxes, traj, margin=margin, landing=landing, tube=False)
    return Refinement(True, g2, traj, rho, before, after)
