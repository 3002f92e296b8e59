"""The fusion of vision and IMU poses (fuse, §2.4.3): frames and split of the joined estimates,
the EKF run afresh per collection run, the fused score, and the model inputs of --method dnn.

The logs are joined as the lifting stages join them (cbtools.pose.lifting.logio).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cbtools.log import LogReader
from cbtools.pose.estimates import Keypoints


def frame_times(*kps: Keypoints | None) -> np.ndarray:
    """Sorted union of the log times of the given topics."""
    ts = [k.t_ns for k in kps if k is not None]
    return np.unique(np.concatenate(ts)) if ts else np.zeros(0, np.int64)


def split_of(t_ns: np.ndarray, *kps: Keypoints | None) -> tuple[np.ndarray, np.ndarray]:
    """(is_val (N,), run (N,)) of each frame from the first topic that has the frame."""
    is_val = np.zeros(len(t_ns), bool)
    run = np.zeros(len(t_ns), np.int64)
    done = np.zeros(len(t_ns), bool)
    for k in kps:
        if k is None:
            continue
        rows = k.index_of(t_ns)
        new = (rows >= 0) & ~done
        is_val[new], run[new] = k.is_val[rows[new]], k.run[rows[new]]
        done |= new
    return is_val, run


def run_segments(t_ns: np.ndarray, run: np.ndarray) -> list[np.ndarray]:
    """Row indices of each collection run, in time order: a new segment where the run
    changes (so a run seen twice apart in time is two sequences)."""
    if not len(t_ns):
        return []
    cut = np.flatnonzero(np.diff(run) != 0) + 1
    return np.split(np.arange(len(t_ns)), cut)


def segment_dt(t_ns: np.ndarray) -> float:
    """s between frames of one sequence: the median difference (1 s for a single frame)."""
    d = np.diff(t_ns)
    d = d[d > 0]
    return float(np.median(d)) * 1e-9 if len(d) else 1.0


def ekf_fuse(t_ns: np.ndarray, run: np.ndarray, imu: np.ndarray, vision: np.ndarray,
             q: float, r: float, p0: float | None) -> np.ndarray:
    """(N, K, 3) m: `ekf.fuse_ekf` run afresh on each collection run's frames.

    t_ns, run (N,) sorted by time; imu, vision (N, K, 3) m, NaN missing.
    """
    from cbtools.pose.fusion.ekf import fuse_ekf

    out = np.full_like(imu, np.nan)
    for rows in run_segments(t_ns, run):
        out[rows] = fuse_ekf(imu[rows], vision[rows], segment_dt(t_ns[rows]), q, r, p0)
    return out


def fused_score(vision_score: np.ndarray, imu: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """(N, K): the larger of the vision score used and 1 where the IMU keypoint is present;
    0 where nothing was fused (NaN) or the position is only predicted."""
    s = np.maximum(np.nan_to_num(vision_score), np.isfinite(imu).all(axis=2).astype(np.float64))
    return np.where(np.isfinite(xyz).all(axis=2), s, 0.0)


def model_inputs(paths: list[Path]) -> list[Path]:
    """The inputs that are model logs (a cbtools.model record)."""
    from cbtools.model_log import MODEL_RECORD

    out = []
    for p in paths:
        with LogReader(p) as r:
            if MODEL_RECORD in r.metadata():
                out.append(p)
    return out
