"""Demonstration videos of the CTRL method (§3.4.3, Fig 3.22) as arrays: the frames' times and
tile poses of a demonstration, and the scripted expert's demonstrations in random scenes.

A video is T frames (default 25) at times ``linspace(t0, t_end, T)`` of a demonstration (tile
positions interpolated linearly, orientations by slerp between the neighbouring samples), so
frame 0 is the start (the context of §3.4.2) and frame T-1 the tile set down in its cell. On a
log: cbtools.ctrl.videos.logio.

Poses (N, 7) [x, y, z, qx, qy, qz, qw] are tile poses, m, world frame; times int ns.
"""

from __future__ import annotations

import numpy as np

from cbtools.ctrl.videos.scene import Scene, random_scene
from cbtools.errors import BadInput

EXPERT_SAMPLES = (600, 1200)
"""Samples of the scripted expert's demonstrations for the videos (collect-demos records
2,000-6,000; a video keeps 25 of them, and the collision check runs on every sample)."""
MAX_SCENE_DRAWS = 20
"""expert_videos: scenes drawn for one video before giving up."""


def video_times(t_ns: np.ndarray, frames: int) -> np.ndarray:
    """(frames,) int64 ns: `frames` evenly spaced times from the first to the last of t_ns."""
    t = np.asarray(t_ns, np.int64)
    if len(t) < 1:
        raise ValueError("a demonstration with no samples")
    if frames < 2:
        raise ValueError(f"frames must be at least 2, got {frames}")
    return np.round(np.linspace(float(t[0]), float(t[-1]), int(frames))).astype(np.int64)


def _slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Row-wise slerp of unit quaternions (M, 4) at fractions s (M,)."""
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-6
    w0 = np.where(small, 1.0 - s, np.sin((1.0 - s) * theta) / np.where(small, 1.0, sin))
    w1 = np.where(small, s, np.sin(s * theta) / np.where(small, 1.0, sin))
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def sample_video(t_ns: np.ndarray, poses: np.ndarray, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """The video's frame times (T,) int64 ns and tile poses (T, 7) of a demonstration sampled
    at t_ns (N,) (non-decreasing) with poses (N, 7): `video_times`, positions interpolated
    linearly and orientations by slerp between the samples either side. Frame 0 is the first
    sample, frame T-1 the last."""
    t = np.asarray(t_ns, np.int64)
    p = np.asarray(poses, float).reshape(-1, 7)
    if len(t) != len(p):
        raise ValueError(f"{len(t)} times but {len(p)} poses")
    if np.any(np.diff(t) < 0):
        raise ValueError("the sample times decrease")
    tv = video_times(t, frames)
    q = p[:, 3:7] / np.linalg.norm(p[:, 3:7], axis=1, keepdims=True)
    if len(t) == 1:
        return tv, np.repeat(np.r_[p[0, :3], q[0]][None], len(tv), axis=0)
    i = np.clip(np.searchsorted(t, tv, side="right") - 1, 0, len(t) - 2)
    span = (t[i + 1] - t[i]).astype(float)
    s = np.where(span > 0, (tv - t[i]) / np.where(span > 0, span, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    pos = p[i, :3] + s[:, None] * (p[i + 1, :3] - p[i, :3])
    quat = _slerp(q[i], q[i + 1], s)
    quat *= np.sign(quat[:, 3:4] + 1e-12)
    return tv, np.c_[pos, quat]


def expert_videos(n: int, rng: np.random.Generator, cell: str = "realistic",
                  progress=None) -> list[tuple[Scene, np.ndarray, np.ndarray]]:
    """n demonstrations of the scripted expert in random scenes (`scene.random_scene`): a list
    of (Scene "expert_<k>", t_ns (N,), tile poses (N, 7)), times from 0.

    The expert checks the tile alone (`expert.expert_demo(..., arm=False)`: the robot is not in
    the videos); a scene it finds no way into (BadInput) is skipped and another drawn from the
    same generator, so the result is still a function of the seed. BadInput after
    MAX_SCENE_DRAWS failed draws for one video."""
    from cbtools.lfd.demos.expert import ExpertStyle, expert_demo
    from cbtools.sim import ceiling as C

    style = ExpertStyle(samples=EXPERT_SAMPLES, rot_drift_deg=C.ROT_DRIFT_DEG[cell])
    out = []
    it = range(n) if progress is None else progress(range(n), total=n, description="expert demonstrations")
    for k in it:
        for _ in range(MAX_SCENE_DRAWS):
            scene = random_scene(k, rng, cell)
            try:
                d = expert_demo(scene.spec(), scene.start, rng, style, name=scene.name, arm=False)
            except BadInput:
                continue
            out.append((scene, d.t_ns, d.poses))
            break
        else:
            raise BadInput(f"--scenes: the scripted expert found no way in for {MAX_SCENE_DRAWS} "
                           f"random scenes in a row (cell model {cell})")
    return out
