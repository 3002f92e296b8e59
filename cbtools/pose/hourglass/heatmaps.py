"""Gaussian heatmap targets and their decoding with sub-pixel refinement (§2.4.1, Eq 2.1).

Pixel convention (the one of ``Keypoints2D``): coordinate 0 is the centre of the first pixel,
so heatmap pixel (row i, col j) has its centre at (x, y) = (j, i) in heatmap px.

* ``render`` draws the target G(X_L) of Eq 2.1: one unnormalised Gaussian per keypoint, peak
  1 at the keypoint, standard deviation ``sigma`` heatmap px (the seed: 1 px).
* ``decode`` finds, per keypoint, the arg-max pixel and refines it to sub-pixel precision:

  - ``"argmax"``:  the integer pixel;
  - ``"quarter"``: Newell et al.'s shift of a quarter pixel toward the higher neighbour,
    per axis;
  - ``"dark"`` (default): DARK (Zhang et al., CVPR 2020): smooth the heatmap with a Gaussian
    (rescaled to keep its maximum), take the log, and move by one Newton step of the
    second-order Taylor expansion at the maximum, ``mu = m - H^-1 g`` (g, H: gradient and
    Hessian of the log by central differences). For an exact Gaussian the log is a
    quadratic and the step lands on the centre. Where the Hessian is not negative definite
    (a flat or a saddle-shaped top) or the step leaves the pixel's neighbourhood, the
    quarter shift is used instead.

  The confidence of a keypoint is the peak value of its (unsmoothed) heatmap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter

METHODS = ("argmax", "quarter", "dark")
"""Sub-pixel refinements ``decode`` knows."""
LOG_FLOOR = 1e-10
"""Smallest heatmap value taken into the log of DARK (network outputs can be <= 0)."""


def render(points: np.ndarray, size: int | tuple[int, int], sigma: float = 1.0,
           valid: np.ndarray | None = None) -> np.ndarray:
    """Gaussian target heatmaps.

    points : (..., K, 2) heatmap px (x, y); NaN rows give an all-zero map.
    size   : heatmap side (square) or (height, width), px.
    sigma  : standard deviation, heatmap px.
    valid  : optional (..., K) bool; False gives an all-zero map.
    Returns (..., K, H, W) float32, exp(-|p - mu|^2 / (2 sigma^2)), peak 1 at the keypoint.
    """
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0 heatmap px, got {sigma}")
    h, w = (size, size) if np.isscalar(size) else size
    pts = np.asarray(points, dtype=np.float64)
    ok = np.isfinite(pts).all(axis=-1)
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool)
    x = np.where(ok, pts[..., 0], 0.0)[..., None, None]
    y = np.where(ok, pts[..., 1], 0.0)[..., None, None]
    cols = np.arange(w, dtype=np.float64)
    rows = np.arange(h, dtype=np.float64)[:, None]
    # separable: exp(-dx^2/2s^2) * exp(-dy^2/2s^2)
    gx = np.exp(-((cols - x) ** 2) / (2.0 * sigma**2))
    gy = np.exp(-((rows - y) ** 2) / (2.0 * sigma**2))
    return (gx * gy * ok[..., None, None]).astype(np.float32)


@dataclass(frozen=True)
class Decoded:
    """Keypoints decoded from heatmaps."""

    points: np.ndarray
    """(..., K, 2) heatmap px (x, y)."""
    score: np.ndarray
    """(..., K) peak value of each heatmap (the confidence; ~1 for a perfect prediction)."""


def decode(heatmaps: np.ndarray, method: str = "dark", blur_sigma: float = 1.0) -> Decoded:
    """Keypoints and confidences of heatmaps (..., K, H, W).

    method     : one of METHODS.
    blur_sigma : DARK's smoothing, heatmap px (0: none); the seed's target sigma is 1 px.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    hm = np.asarray(heatmaps, dtype=np.float64)
    lead, (h, w) = hm.shape[:-2], hm.shape[-2:]
    flat = hm.reshape(-1, h, w)
    score = flat.reshape(len(flat), -1).max(axis=1)
    # a non-finite heatmap (a diverged network) has no maximum: its keypoint is missing
    finite = np.isfinite(flat).all(axis=(1, 2))
    flat = np.where(finite[:, None, None], flat, 0.0)
    if method == "dark" and blur_sigma > 0:
        sm = gaussian_filter(flat, sigma=(0, blur_sigma, blur_sigma), mode="constant")
        peak = sm.reshape(len(sm), -1).max(axis=1)
        # DARK keeps the maximum of the modulated map equal to the original's
        scale = np.divide(score, peak, out=np.ones_like(score), where=peak > 0)
        sm = sm * np.where(finite, scale, 1.0)[:, None, None]
    else:
        sm = flat
    idx = sm.reshape(len(sm), -1).argmax(axis=1)
    row, col = np.divmod(idx, w)
    pts = np.stack([col, row], axis=1).astype(np.float64)
    if method != "argmax":
        pts += _quarter_shift(sm, row, col)
    if method == "dark":
        step, good = _taylor_step(sm, row, col)
        pts = np.where(good[:, None], np.stack([col, row], axis=1) + step, pts)
    pts[~finite] = np.nan
    score = np.where(finite, score, np.nan)
    return Decoded(points=pts.reshape(*lead, 2), score=score.reshape(lead))


def _neighbours(hm: np.ndarray, row: np.ndarray, col: np.ndarray) -> np.ndarray:
    """(N, 3, 3) values around (row, col) of each map (N, H, W), edges replicated."""
    h, w = hm.shape[1:]
    r = np.clip(row[:, None] + np.arange(-1, 2), 0, h - 1)
    c = np.clip(col[:, None] + np.arange(-1, 2), 0, w - 1)
    n = np.arange(len(hm))[:, None, None]
    return hm[n, r[:, :, None], c[:, None, :]]


def _quarter_shift(hm: np.ndarray, row: np.ndarray, col: np.ndarray) -> np.ndarray:
    """(N, 2) shift (dx, dy) of +-0.25 px toward the higher neighbour, 0 on a tie or an edge."""
    nb = _neighbours(hm, row, col)
    h, w = hm.shape[1:]
    dx = 0.25 * np.sign(nb[:, 1, 2] - nb[:, 1, 0]) * ((col > 0) & (col < w - 1))
    dy = 0.25 * np.sign(nb[:, 2, 1] - nb[:, 0, 1]) * ((row > 0) & (row < h - 1))
    return np.stack([dx, dy], axis=1)


def _taylor_step(hm: np.ndarray, row: np.ndarray, col: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DARK's Newton step -H^-1 g on log(hm) at (row, col): (N, 2) (dx, dy) and (N,) usable."""
    h, w = hm.shape[1:]
    lg = np.log(np.maximum(_neighbours(hm, row, col), LOG_FLOOR))
    # central differences on the 3x3 neighbourhood; [r, c] = [y, x]
    gx = 0.5 * (lg[:, 1, 2] - lg[:, 1, 0])
    gy = 0.5 * (lg[:, 2, 1] - lg[:, 0, 1])
    hxx = lg[:, 1, 2] - 2.0 * lg[:, 1, 1] + lg[:, 1, 0]
    hyy = lg[:, 2, 1] - 2.0 * lg[:, 1, 1] + lg[:, 0, 1]
    hxy = 0.25 * (lg[:, 2, 2] - lg[:, 2, 0] - lg[:, 0, 2] + lg[:, 0, 0])
    det = hxx * hyy - hxy**2
    # a maximum: negative-definite Hessian
    good = (hxx < 0) & (det > 0)
    safe = np.where(good, det, 1.0)
    # -H^-1 g with H^-1 = [[hyy, -hxy], [-hxy, hxx]] / det
    dx = -(hyy * gx - hxy * gy) / safe
    dy = -(-hxy * gx + hxx * gy) / safe
    inside = (row > 0) & (row < h - 1) & (col > 0) & (col < w - 1)
    good &= inside & (np.abs(dx) <= 1.0) & (np.abs(dy) <= 1.0)
    return np.stack([dx, dy], axis=1), good
