"""The virtual robot's planner: joint mode and Cartesian path mode (section 4.4.1), and the
trajectories of the paper's experiments (section 4.5.1). Plans are (N, 7) joint arrays in
frame-slot order A1..A6, E1, one row per control tick of ``dt`` seconds."""
from __future__ import annotations

import itertools
import math

import numpy as np

from cbtools.twin.kinematics import Chain, slerp_poses

#: Named trajectories of --trajectory (anything else is a log path).
EXPERIMENTS = ("reach", "x", "y", "z", "triangle", "cartesian", "random")
REACH_WAYPOINTS = 1500
"""The MATLAB reaching trajectory of experiment 2 had 1,500 waypoints ..."""
REACH_RATE = 100.0
"""... sent by the seed's MATLAB planner at up to 100 Hz (section 4.6): 15 s, one waypoint per
tick at the default rate; other control rates resample the same motion."""


def joint_mode(q_start, q_goal, vmax, amax, dt: float) -> np.ndarray:
    """Goal joints -> time-parameterised trajectory (N, 7) within velocity and acceleration limits.

    All joints share one trapezoidal profile s(t) in [0, 1] (they start and stop together,
    as MoveIt's time parameterisation does). With c = T - t_a the cruise-plus-accel time:
    joint j needs c >= d_j / vmax_j and t_a c >= d_j / amax_j; the smallest T = t_a + c is
    c = V, t_a = A / V when V^2 >= A, else the triangle t_a = c = sqrt(A).
    """
    q0, q1 = np.asarray(q_start, float), np.asarray(q_goal, float)
    d = np.abs(q1 - q0)
    vmax, amax = np.asarray(vmax, float), np.asarray(amax, float)
    moving = d > 0
    if not np.any(moving):
        return q0[None, :].copy()
    V = float(np.max(d[moving] / vmax[moving]))
    A = float(np.max(d[moving] / amax[moving]))
    if V * V >= A:
        c, ta = V, A / V
    else:
        c = ta = math.sqrt(A)
    T = ta + c
    t = np.arange(0.0, T + dt, dt)
    t[-1] = min(t[-1], T)
    s = _trapezoid(np.minimum(t, T), ta, T)
    return q0 + s[:, None] * (q1 - q0)


def _trapezoid(t: np.ndarray, ta: float, T: float) -> np.ndarray:
    """Normalised trapezoidal position profile, s(0)=0, s(T)=1, peak speed 1/(T-ta)."""
    v = 1.0 / (T - ta)
    a = v / ta
    return np.where(t < ta, 0.5 * a * t * t,
                    np.where(t <= T - ta, 0.5 * a * ta * ta + v * (t - ta),
                             1.0 - 0.5 * a * (T - t) ** 2))


def cartesian_path(ch: Chain, q_seed, waypoints: np.ndarray, speed_m_s: float, dt: float,
                   max_ik_error_m: float = 1e-4, ik_step_m: float = 0.001) -> np.ndarray:
    """Waypoints (K, 4, 4) root_T_tool0 -> joints (N, 7): straight lines at ``speed_m_s``,
    orientation slerped, IK every ``ik_step_m`` along the path (seeded by the previous
    solution), then resampled in time to one row per control tick ``dt``."""
    q = np.array(q_seed, float)
    rows, times = [q.copy()], [0.0]
    here = ch.fk(q)
    t = 0.0
    for target in waypoints:
        length = float(np.linalg.norm(target[:3, 3] - here[:3, 3]))
        n = max(2, int(math.ceil(length / ik_step_m)) + 1)
        for k, pose in enumerate(slerp_poses(here, target, n)[1:], start=1):
            q, err = ch.ik(pose, q)
            if err > max_ik_error_m:
                raise ValueError(f"Cartesian path leaves the reachable workspace (IK error {err * 1e3:.2f} mm)")
            rows.append(q.copy())
            times.append(t + length * k / (n - 1) / speed_m_s)
        t += length / speed_m_s
        here = target
    return resample(np.array(times), np.array(rows), dt)


def _offset(T: np.ndarray, dxyz) -> np.ndarray:
    out = T.copy()
    out[:3, 3] = T[:3, 3] + np.asarray(dxyz, float)
    return out


def work_pose(ch: Chain) -> np.ndarray:
    """Start of the Cartesian experiments: home with the wrist bent (A5 = 40 deg), away from
    the A4/A6 singularity of the stretched wrist at home."""
    q = ch.home.copy()
    q[1] += 0.2
    q[2] -= 0.2
    q[4] = np.deg2rad(40.0)
    return q


def cartesian_waypoints(ch: Chain, q_start, motion: str, size_m: float = 0.3) -> np.ndarray:
    """The four Cartesian motions of experiment 1/4: out and back along x, y, z, or a triangle."""
    T0 = ch.fk(q_start)
    s = size_m
    if motion in ("x", "y", "z"):
        d = np.zeros(3); d["xyz".index(motion)] = s
        return np.stack([_offset(T0, d), T0])
    if motion == "triangle":
        return np.stack([_offset(T0, [0, s, 0]), _offset(T0, [0, s / 2, s]), T0])
    raise ValueError(f"unknown Cartesian motion '{motion}'")


def reach_trajectory(ch: Chain, n: int = REACH_WAYPOINTS) -> np.ndarray:
    """A smooth reaching motion (minimum-jerk out to a reach pose and back), n waypoints, E1 fixed."""
    q0 = ch.home.copy()
    q1 = q0 + np.array([0.6, 0.35, -0.45, 0.5, 0.6, -0.8, 0.0])
    q1 = np.clip(q1, ch.lower, ch.upper)
    u = np.linspace(0.0, 2.0, n)
    u = np.where(u <= 1.0, u, 2.0 - u)
    s = 10 * u**3 - 15 * u**4 + 6 * u**5          # minimum jerk
    return q0 + s[:, None] * (q1 - q0)


def random_goals(ch: Chain, n_goals: int, seed: int, margin: float = 0.15) -> np.ndarray:
    """n_goals random goal joint vectors (n, 7) inside the limits (with E1 on the kr120)."""
    rng = np.random.default_rng(seed)
    lo, hi = ch.lower.copy(), ch.upper.copy()
    span = hi - lo
    lo, hi = lo + margin * span, hi - margin * span
    lo[3:6], hi[3:6] = np.maximum(lo[3:6], -1.5), np.minimum(hi[3:6], 1.5)   # keep the wrist tidy
    goals = ch.home + np.zeros((n_goals, 7))
    s = ch.slots
    goals[:, s] = rng.uniform(lo[s], hi[s], size=(n_goals, len(s)))
    return goals


def experiment_plan(ch: Chain, name: str, dt: float, *, seed: int = 0, vel_scale: float = 0.5,
                    n_goals: int = 10, cartesian_speed_m_s: float = 0.25) -> np.ndarray:
    """Plan (N, 7) for a named experiment, starting and ending at home."""
    vmax = ch.vmax * vel_scale
    vmax[vmax == 0] = 1.0
    amax = 2.0 * vmax
    home = ch.home
    if name == "reach":
        q = reach_trajectory(ch)
        return resample(np.arange(len(q)) / REACH_RATE, q, dt) if abs(dt * REACH_RATE - 1) > 1e-9 else q
    if name in ("x", "y", "z", "triangle"):
        q0 = work_pose(ch)
        return cartesian_path(ch, q0, cartesian_waypoints(ch, q0, name), cartesian_speed_m_s, dt)
    if name == "cartesian":
        return np.concatenate([p for _, p in experiment_segments(ch, name, dt,
                                                                  cartesian_speed_m_s=cartesian_speed_m_s)])
    if name == "random":
        pts = [home, *random_goals(ch, n_goals, seed), home]
        return np.concatenate([joint_mode(a, b, vmax, amax, dt) for a, b in itertools.pairwise(pts)])
    raise ValueError(f"unknown experiment '{name}'; one of {', '.join(EXPERIMENTS)} or a log path")


def experiment_segments(ch: Chain, name: str, dt: float, **kw) -> list[tuple[str, np.ndarray]]:
    """The named trajectories a plan is made of, in order: x, y, z, triangle for 'cartesian'
    (each a run of Table 4.1), else the one trajectory."""
    if name == "cartesian":
        speed = kw.get("cartesian_speed_m_s", 0.25)
        return [(m, experiment_plan(ch, m, dt, cartesian_speed_m_s=speed)) for m in ("x", "y", "z", "triangle")]
    return [(name, experiment_plan(ch, name, dt, **kw))]


def segment_bounds(segments: list[tuple[str, np.ndarray]]) -> list[tuple[str, int, int]]:
    """(name, first plan index, end plan index (exclusive)) of each segment of a concatenated plan."""
    out, a = [], 0
    for name, p in segments:
        out.append((name, a, a + len(p)))
        a += len(p)
    return out


def resample(t_s: np.ndarray, q: np.ndarray, dt: float) -> np.ndarray:
    """A recorded joint stream (t (N,), q (N, 7)) resampled to one row per dt."""
    t = np.asarray(t_s, float) - float(t_s[0])
    grid = np.arange(0.0, t[-1] + 1e-12, dt)
    return np.stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])], axis=1)
