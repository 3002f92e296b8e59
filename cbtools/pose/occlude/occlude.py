"""The occlusion evaluation protocol of §2.6.3, as pure functions.

Per repeat (one camera pose) 16 points: 1-3 and 7-9 clear, 4-6 IMU data missing, 10-12 the
bucket area of the image covered by a rectangle of the dataset's mean colour, 13-16 both.
With another number of points the phase boundaries scale with it.
"""

from __future__ import annotations

import numpy as np

PAPER_POINTS = 16
# (first, last) point of each phase for 16 points: imu missing, image covered, both.
_IMU, _IMAGE, _BOTH = (4, 6), (10, 12), (13, 16)


def _scaled(span: tuple[int, int], n: int) -> tuple[int, int]:
    lo = int(round((span[0] - 1) * n / PAPER_POINTS)) + 1
    hi = int(round(span[1] * n / PAPER_POINTS))
    return lo, max(lo, hi)


def protocol(n: int = PAPER_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(imu_missing (n,), image_occluded (n,)) bools for points 1..n."""
    p = np.arange(1, n + 1)
    imu = np.zeros(n, dtype=bool)
    img = np.zeros(n, dtype=bool)
    for span, (a, b) in ((_IMU, (True, False)), (_IMAGE, (False, True)), (_BOTH, (True, True))):
        lo, hi = _scaled(span, n)
        sel = (p >= lo) & (p <= hi)
        imu |= sel & a
        img |= sel & b
    return imu, img


def select_points(n_frames: int, n_points: int = PAPER_POINTS) -> np.ndarray:
    """Indices of n_points frames spread evenly over a run of n_frames (all when equal)."""
    if n_frames < n_points:
        raise ValueError(f"a repeat needs {n_points} frames, this one has {n_frames}")
    return np.unique(np.round(np.linspace(0, n_frames - 1, n_points)).astype(int))


def imu_gaps(times: np.ndarray, missing: np.ndarray) -> list[tuple[float, float]]:
    """Windows (start, end) in the units of ``times`` where IMU data is removed.

    A missing point owns the time from halfway to its previous point to halfway to its next
    one (the first/last point mirror their one neighbour); contiguous points merge.
    """
    t = np.asarray(times, dtype=np.float64)
    if len(t) == 1:
        return [(t[0], t[0])] if missing[0] else []
    mid = (t[1:] + t[:-1]) / 2
    lo = np.r_[t[0] - (t[1] - t[0]) / 2, mid]
    hi = np.r_[mid, t[-1] + (t[-1] - t[-2]) / 2]
    out: list[tuple[float, float]] = []
    for i in np.flatnonzero(missing):
        if out and np.isclose(out[-1][1], lo[i]):
            out[-1] = (out[-1][0], hi[i])
        else:
            out.append((lo[i], hi[i]))
    return out


def bucket_rect(mask: np.ndarray, points_uv: np.ndarray, margin: float) -> np.ndarray | None:
    """(4,) int x0, y0, x1, y1 (inclusive) around the bucket's pixels and its keypoints.

    mask      : (H, W) bool, pixels rendered as the bucket;
    points_uv : (M, 2) px, projected bucket keypoints (NaN/outside ones are ignored);
    margin    : added on each side as a fraction of the larger box side (plus 1 px).
    None when neither the mask nor a keypoint is in the image.
    """
    h, w = mask.shape
    rows, cols = np.nonzero(mask)
    xs, ys = list(cols.astype(float)), list(rows.astype(float))
    for u, v in np.asarray(points_uv, dtype=np.float64).reshape(-1, 2):
        if np.isfinite(u) and np.isfinite(v) and -0.5 <= u < w - 0.5 and -0.5 <= v < h - 0.5:
            xs.append(u)
            ys.append(v)
    if not xs:
        return None
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    m = margin * max(x1 - x0, y1 - y0) + 1.0
    return np.array([max(0, np.floor(x0 - m)), max(0, np.floor(y0 - m)),
                     min(w - 1, np.ceil(x1 + m)), min(h - 1, np.ceil(y1 + m))], dtype=int)


def fill_rect(rgb: np.ndarray, rect: np.ndarray, colour) -> np.ndarray:
    """A copy of rgb (H, W, 3) with rect (inclusive) painted ``colour``."""
    out = np.array(rgb, copy=True)
    x0, y0, x1, y1 = (int(v) for v in rect)
    out[y0:y1 + 1, x0:x1 + 1] = np.asarray(colour, dtype=out.dtype)
    return out
