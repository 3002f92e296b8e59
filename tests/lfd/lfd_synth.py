"""Synthetic demonstrations with known geometry for the LfD tests and fixtures."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def tube_demos(m: int = 8, n: int = 400, radius: float = 0.05, length: float = 1.0,
               phase: float = 0.3) -> np.ndarray:
    """(m, n, 7) demos on a straight tube along +z of the given radius, identity orientation."""
    s = np.linspace(0.0, length, n)
    out = []
    for i in range(m):
        a = phase + 2 * np.pi * i / m
        pos = np.stack([np.full(n, radius * np.cos(a)), np.full(n, radius * np.sin(a)), s], 1)
        out.append(np.hstack([pos, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))]))
    return np.stack(out)


def arc_demos(m: int = 8, n: int = 600, big_r: float = 1.0, radius: float = 0.05,
              sweep: float = np.pi / 2) -> np.ndarray:
    """(m, n, 7) demos on a tube of radius ``radius`` around a planar arc of radius big_r.

    The arc lies in the x-y plane around the origin; in each normal plane the demos sit on a
    circle spanned by the radial direction and +z.
    """
    u = np.linspace(0.0, sweep, n)
    centre = np.stack([big_r * np.cos(u), big_r * np.sin(u), np.zeros(n)], 1)
    radial = np.stack([np.cos(u), np.sin(u), np.zeros(n)], 1)
    up = np.array([0.0, 0.0, 1.0])
    out = []
    for i in range(m):
        a = 2 * np.pi * i / m
        pos = centre + radius * (np.cos(a) * radial + np.sin(a) * up)
        out.append(np.hstack([pos, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))]))
    return np.stack(out)


def insertion_demos(m: int = 4, n_raw=(500, 700, 900, 650), seed: int = 0,
                    pause: bool = True) -> list[np.ndarray]:
    """Raw demos (N_i, 7) of a lift through a narrow opening at z = 1, then a settle onto z = 1.

    Path: from below (spread start), up through (0, 0, 1) tilted 40 deg about x, to z = 1.3,
    level out, then down onto (0, 0, 1) level. Each demo has its own speed profile, an idle
    pause and its own sample count, so index k is a different phase in each.
    """
    rng = np.random.default_rng(seed)
    out = []
    for i in range(m):
        start = np.array([0.0, -0.3, 0.4]) + rng.normal(0.0, 0.03, 3)
        keys = np.array([start, [0.0, -0.05, 0.8], [0.0, 0.0, 1.0], [0.0, 0.05, 1.3],
                         [0.0, 0.0, 1.3], [0.0, 0.0, 1.0]])
        keys[1:4] += rng.normal(0.0, 1.0, (3, 3)) * np.array([[0.02], [0.001], [0.02]])  # narrow at the opening
        tilt = np.radians(40.0 + rng.uniform(-2, 2))
        rots = Rotation.from_euler("x", np.array([0.0, tilt, tilt, tilt, 0.0, 0.0])[:, None])
        n = n_raw[i % len(n_raw)]
        seg_t = rng.uniform(0.7, 1.3, len(keys) - 1)
        t_key = np.concatenate([[0.0], np.cumsum(seg_t)])
        t = np.linspace(0.0, t_key[-1], n)
        if pause:  # an idle stretch: the person stops between two segments
            p0 = t_key[2]
            t = np.where((t > p0) & (t < p0 + 0.3 * seg_t[2]), p0, t)
        seg = np.clip(np.searchsorted(t_key, t, side="right") - 1, 0, len(keys) - 2)
        s = (t - t_key[seg]) / (t_key[seg + 1] - t_key[seg])
        s = s * s * (3 - 2 * s)
        pos = keys[seg] + s[:, None] * (keys[seg + 1] - keys[seg])
        q = np.empty((n, 4))
        for k in range(len(keys) - 1):
            sel = seg == k
            if sel.any():
                q[sel] = Slerp([0, 1], rots[k:k + 2])(s[sel]).as_quat()
        out.append(np.hstack([pos, q]))
    return out


def write_demos_log(path, demos, frame_id: str = "world", rate_hz: float = 50.0) -> None:
    """Demos as a user's recording: /demos/d<i>/ee_pose PoseStamped, one after another.

    (fixtures/align/input.mcap was written by ``write_demos_log(path, insertion_demos(3,
    n_raw=(140, 180, 220)))``.)
    """
    from cbtools.lfd.gc.logio import POSE_TYPE, pose_msg
    from cbtools.log import LogWriter

    t0 = 0
    with LogWriter(path) as w:
        for i, d in enumerate(demos):
            for k, row in enumerate(d):
                t = t0 + int(k * 1e9 / rate_hz)
                w.write(f"/demos/d{i}/ee_pose", POSE_TYPE, pose_msg(row, frame_id, t), log_time_ns=t)
            t0 = t + 1_000_000_000
