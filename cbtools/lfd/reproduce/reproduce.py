"""Skill reproduction in a generalized cylinder: Algorithm 1 (Eq 3.13-3.15), the orientation
constraint of Algorithm 2 (GC / GCO with one or several critical orientations) and the
trajectory adaptation of Algorithm 3 for new start and target locations.

API (stable)
------------
reproduce(gc, start_xyz, target_xyz=None, method="gco", rng=None, **opts) -> (L, 7) trajectory
reproduce_detail(...) -> Reproduction        the same, with the case taken and the GC used
sample_section_point(gc, s, rng, eta_max=1.0) -> (3,)   a random point inside cross-section s
project_step(gc, p_t, t, eta) -> (3,)                   one literal plane-to-plane step
orientations(gc, s0, method, table=None) -> (n - s0, 4) the orientation profile alone
check_start(gc, start_xyz, target_xyz=None)             ValueError for a start too far from the GC

method: "gc" (slerp from the start to the final orientation, no constraint), "gco1" (the one
critical orientation at the insertion point), "gco" (every critical orientation of §3.5.3).
Trajectory rows are x, y, z [m] + qx, qy, qz, qw in the GC's frame; the first row is the start.

Algorithm 1 in closed form: Eq 3.13's T_t^{t+1} carries p_t's coordinates in frame S_t to
S_{t+1}, so its angle theta in the (v, xi) plane is kept, and Eq 3.15 puts p_{t+1} at the
kept ratio eta of the boundary radius along that angle. Hence, for every t at once,
    p_t = Gamma(t) + eta * rho_t(theta) * (cos theta v_t + sin theta xi_t),
which ``project_step`` reproduces step by step (the tests check both agree). With eta <= 1
the trajectory never leaves the cylinder. Algorithm 3: a target translates the demos so the
directrix ends on it; a start inside the GC starts at its cross-section (case 1); a start on
the first plane (within ``coplanar_tol``) but outside is joined by a straight line to the
point of S_0 at ratio ``eta_outside`` along its angle (case 2; a start just off the plane
but within the radius keeps its own ratio); any other start becomes the vertex of a GC
rebuilt from straight lines to every demo's start, p_1 drawn on S_1 (case 3). ``converge`` (default on)
lets eta fall smoothly to 0 after the insertion point, so the trajectory ends on the directrix end, the target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.lfd import checks as K
from cbtools.lfd import quat as Q
from cbtools.lfd.gc.gc import GC, build_gc

METHODS = ("gc", "gco1", "gco")


@dataclass(frozen=True)
class Reproduction:
    trajectory: np.ndarray
    """(L, 7) poses, xyz [m] + xyzw."""
    case: str
    """'inside' (Algorithm 3 case 1), 'coplanar' (case 2), 'vertex' (case 3)."""
    gc: GC
    """The cylinder the trajectory was sampled in (translated / rebuilt by Algorithm 3)."""
    start_index: int
    """Cross-section of the GC where Algorithm 1 began."""
    eta: float
    """Eq 3.14 similarity ratio kept along the trajectory."""
    theta: float
    """Angle (rad) of the trajectory in the moving (v, xi) planes."""


def sample_section_point(gc: GC, s: int, rng: np.random.Generator, eta_max: float = 1.0) -> np.ndarray:
    """A point drawn uniformly by area inside cross-section s, scaled to eta <= eta_max."""
    theta = rng.uniform(0.0, 2 * np.pi)
    eta = eta_max * np.sqrt(rng.uniform(0.0, 1.0))
    return _point(gc, s, eta, theta)


def _point(gc: GC, s: int, eta: float, theta: float) -> np.ndarray:
    r = eta * gc.radius_at(theta, np.array([s]))[0]
    f = gc.frames[s]
    return gc.directrix[s] + r * (np.cos(theta) * f[:, 0] + np.sin(theta) * f[:, 1])


def project_step(gc: GC, p_t: np.ndarray, t: int, eta: float) -> np.ndarray:
    """One step S_t -> S_{t+1} of Algorithm 1, literally (Eq 3.13-3.15)."""
    local = gc.frames[t].T @ (np.asarray(p_t, float) - gc.directrix[t])
    # Eq 3.13: p'_{t+1} = T_t^{t+1} p_t, the same (v, xi) coordinates in the next frame.
    f1 = gc.frames[t + 1]
    p_prime = gc.directrix[t + 1] + local[0] * f1[:, 0] + local[1] * f1[:, 1]
    d = p_prime - gc.directrix[t + 1]
    theta = np.arctan2(d @ f1[:, 1], d @ f1[:, 0])
    # g_{t+1}: the ray Gamma(t+1) -> p'_{t+1} meets the boundary gamma(t+1) at radius |g Gamma|.
    g_len = gc.radius_at(theta, np.array([t + 1]))[0]
    # Eq 3.15: p_{t+1} at eta |g_{t+1} Gamma(t+1)| along the same ray.
    return gc.directrix[t + 1] + eta * g_len * (np.cos(theta) * f1[:, 0] + np.sin(theta) * f1[:, 1])


def eta_taper(gc: GC, s0: int, converge: bool) -> np.ndarray:
    """Factor (n - s0,) on eta: 1, then cosine to 0 from the insertion point to the end."""
    n = gc.n
    w = np.ones(n - s0)
    if not converge:
        return w
    a = max(gc.insertion_index, s0)
    if a >= n - 1:
        return w
    u = (np.arange(a, n) - a) / (n - 1 - a)
    w[a - s0:] = 0.5 * (1 + np.cos(np.pi * u))  # 1 at the insertion point, 0 at the end
    return w


def positions(gc: GC, s0: int, eta: float, theta, converge: bool = True) -> np.ndarray:
    """Algorithm 1 from cross-section s0 with the ratio eta and angle theta kept, (n - s0, 3).

    theta is one angle (the plane-to-plane transfer of Eq 3.13) or one per cross-section.
    """
    rows = np.arange(s0, gc.n)
    th = theta if np.ndim(theta) == 0 else np.asarray(theta, float)
    r = eta * eta_taper(gc, s0, converge) * gc.radius_at(th, rows)
    f = gc.frames[rows]
    c, s = np.cos(th), np.sin(th)
    c, s = (c, s) if np.ndim(th) == 0 else (c[:, None], s[:, None])
    return gc.directrix[rows] + r[:, None] * (c * f[:, :, 0] + s * f[:, :, 1])


def orientations(gc: GC, s0: int, method: str, table: np.ndarray | None = None) -> np.ndarray:
    """Orientation profile from cross-section s0 to the end, (n - s0, 4) xyzw.

    Key frames: the mean orientation at s0, the critical orientations after s0 ("gco1": the
    insertion point only; "gco": all of them; "gc": none) and the final, grid-fitting
    orientation. Between key frames that are not neighbours the slerp is eased
    (3u^2 - 2u^3), so the orientation arrives at each critical one without a jerk.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    n = gc.n
    mean = gc.mean_orientations if table is None else table
    keys = {s0: mean[s0], n - 1: mean[n - 1]}
    if method == "gco1":
        crit = {gc.insertion_index: mean[gc.insertion_index]}
    elif method == "gco":
        crit = {int(i): mean[i] for i in gc.critical_indices}
    else:
        crit = {}
    keys.update({k: v for k, v in crit.items() if k >= s0})
    idx = np.array(sorted(keys))
    kq = Q.sign_continuous(np.array([keys[i] for i in idx]))
    if len(idx) == 1:
        return np.repeat(kq, n - s0, axis=0)
    t = np.arange(s0, n)
    seg = np.clip(np.searchsorted(idx, t, side="right") - 1, 0, len(idx) - 2)
    span = idx[seg + 1] - idx[seg]
    u = (t - idx[seg]) / span
    u = np.where(span > 1, u * u * (3 - 2 * u), u)
    return Q.slerp(kq[seg], kq[seg + 1], u)


def bbox_distance(gc: GC, p: np.ndarray) -> tuple[float, float]:
    """(distance of p from the bounding box of the GC's boundaries and directrix, that box's
    diagonal), m."""
    pts = np.concatenate([gc.boundary().reshape(-1, 3), gc.directrix])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    return float(np.linalg.norm(gap)), float(np.linalg.norm(hi - lo))


def start_limit(gc: GC) -> tuple[float, str]:
    """How far (m) a start may lie from the GC's bounding box, and why (for messages):
    MAX_START_FACTOR bounding-box diagonals, capped at twice the longest tile reach of a robot."""
    from cbtools.sim.ceiling import max_tile_reach

    _, diag = bbox_distance(gc, gc.directrix[0])
    robot, reach = max_tile_reach()
    by_size = K.MAX_START_FACTOR * diag
    if by_size <= 2 * reach:
        return by_size, f"MAX_START_FACTOR = {K.MAX_START_FACTOR:g} x its {diag:.3g} m diagonal"
    return 2 * reach, f"twice the {reach:.3g} m tile reach of {robot}, the longest of cbtools.sim.robots"


def check_start(gc: GC, start_xyz, target_xyz=None, what: str = "the start") -> None:
    """ValueError, before any work, when the start lies farther from the GC (translated to the
    target, if given) than `start_limit`: no robot could carry the tile along that path, and
    Algorithm 3's straight lines to it would be sized by that distance."""
    p0 = np.asarray(start_xyz, float).reshape(3)
    g = gc
    if target_xyz is not None:
        g = gc.translated(np.asarray(target_xyz, float).reshape(3) - gc.directrix[-1])
    if not (np.isfinite(p0).all() and np.isfinite(g.directrix).all()):
        raise ValueError(f"{what} {p0.tolist()} or the target is not finite")
    d, _ = bbox_distance(g, p0)
    limit, why = start_limit(g)
    if d > limit:
        where = "the GC translated to --target" if target_xyz is not None else "the GC"
        raise ValueError(f"{what} ({', '.join(f'{v:g}' for v in p0)}) is {d:.4g} m outside the bounding "
                         f"box of {where}; at most {limit:.4g} m ({why}) is allowed")


def _check_length(k: int, n: int, what: str) -> None:
    if k + n > K.MAX_WAYPOINTS:
        raise ValueError(f"{what} would take {k} waypoints before the GC's {n}, more than "
                         f"MAX_WAYPOINTS = {K.MAX_WAYPOINTS}; start nearer the GC")


def _line(a: np.ndarray, b: np.ndarray, step: float, n: int = 0) -> np.ndarray:
    """Points from a towards b (a included, b excluded) about ``step`` apart (at most
    MAX_WAYPOINTS - n of them: ValueError before allocating more)."""
    k = max(1, int(np.ceil(min(np.linalg.norm(b - a) / max(step, 1e-9), 1e15))))
    _check_length(k, n, "the straight line from the start to the GC")
    u = np.arange(k) / k
    return a + u[:, None] * (b - a)


def connect_demos(gc: GC, p0: np.ndarray) -> np.ndarray:
    """Algorithm 3 case 3: every demo prefixed with a straight line from p0 to its start.

    All demos get the same number of line samples (one phase), sized by the directrix step;
    the orientation along a line is that demo's start orientation. Returns (M, L + n, 7).
    """
    step = float(np.median(np.linalg.norm(np.diff(gc.directrix, axis=0), axis=1)))
    starts = gc.demos[:, 0, :3]
    longest = float(np.linalg.norm(starts - p0, axis=1).max())
    k = max(2, int(np.ceil(min(longest / max(step, 1e-9), 1e15))))
    _check_length(k, gc.n, "the straight lines from the start to every demonstration's start")
    u = np.arange(k) / k  # p0 at u = 0; the demo's own start follows at u = 1
    lines = p0[None, None, :] + u[None, :, None] * (starts[:, None, :] - p0[None, None, :])
    q = np.repeat(gc.demos[:, :1, 3:], k, axis=1)
    return np.concatenate([np.concatenate([lines, q], axis=2), gc.demos], axis=1)


def reproduce_detail(gc: GC, start_xyz, target_xyz=None, method: str = "gco",
                     rng: np.random.Generator | None = None, *, eta_outside: float = 0.5,
                     coplanar_tol: float = 0.01, converge: bool = True) -> Reproduction:
    """Algorithm 3 around Algorithm 1; see the module docstring."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not 0.0 <= eta_outside <= 1.0:
        raise ValueError(f"eta_outside must be in [0, 1], got {eta_outside}")
    rng = rng if rng is not None else np.random.default_rng(0)
    p0 = np.asarray(start_xyz, float).reshape(3)
    if not np.isfinite(p0).all():
        raise ValueError(f"start {p0.tolist()} is not finite")
    g = gc
    if target_xyz is not None:
        pt = np.asarray(target_xyz, float).reshape(3)
        if not np.isfinite(pt).all():
            raise ValueError(f"target {pt.tolist()} is not finite")
        g = gc.translated(pt - gc.directrix[-1])  # translate(D, p_t): the end meets the target

    loc = g.locate(p0)
    if loc.inside:  # case 1: start from the cross-section that holds p0
        s0, eta, theta, case = loc.index, loc.eta, loc.theta, "inside"
        pos = positions(g, s0, eta, theta, converge)
        pos[0] = p0
        traj = np.hstack([pos, orientations(g, s0, method)])
        return Reproduction(traj, case, g, s0, eta, theta)

    plane0 = abs(float(g.frames[0][:, 2] @ (p0 - g.directrix[0])))
    if plane0 <= coplanar_tol:  # case 2: on S_0 but outside: connect p0 to a start on S_0
        local = g.local(p0, 0)
        theta = float(np.arctan2(local[1], local[0]))
        g0 = float(g.radius_at(theta, np.array([0]))[0])
        eta0 = float(np.hypot(local[0], local[1])) / g0 if g0 > 1e-12 else np.inf
        eta = eta0 if eta0 <= 1.0 else eta_outside  # just off the plane: keep its own ratio
        pos = positions(g, 0, eta, theta, converge)
        ori = orientations(g, 0, method)
        step = float(np.median(np.linalg.norm(np.diff(g.directrix, axis=0), axis=1)))
        pre = _line(p0, pos[0], step, len(pos))
        traj = np.vstack([np.hstack([pre, np.repeat(ori[:1], len(pre), 0)]),
                          np.hstack([pos, ori])])
        return Reproduction(traj, "coplanar", g, 0, eta, theta)

    # case 3: connect p0 to every demo's start, rebuild the GC (its S_0 is the vertex p0),
    # sample p_1 at random on S_1 and run Algorithm 1 from there.
    g2 = build_gc(connect_demos(g, p0), g.params)
    p1 = sample_section_point(g2, 1, rng, eta_outside)
    l1 = g2.local(p1, 1)
    theta = float(np.arctan2(l1[1], l1[0]))
    r1 = g2.radius_at(theta, np.array([1]))[0]
    eta = float(np.hypot(l1[0], l1[1]) / r1) if r1 > 1e-12 else 0.0
    pos = np.vstack([p0[None], positions(g2, 1, eta, theta, converge)])
    traj = np.hstack([pos, orientations(g2, 0, method)])
    return Reproduction(traj, "vertex", g2, 1, eta, theta)


def reproduce(gc: GC, start_xyz, target_xyz=None, method: str = "gco",
              rng: np.random.Generator | None = None, **opts) -> np.ndarray:
    """Trajectory (L, 7) from start_xyz (to target_xyz, if given); see reproduce_detail."""
    return reproduce_detail(gc, start_xyz, target_xyz, method, rng, **opts).trajectory
