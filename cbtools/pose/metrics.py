"""The scores of §2.6: Tables 2.3-2.6.

Keypoints are in ``KEYPOINTS`` order (cabin, boom_stick, stick_bucket, bucket_tip); the
components are the bones of ``SKELETON``: boom (cabin-boom_stick), stick
(boom_stick-stick_bucket), bucket (stick_bucket-bucket_tip).

A missing estimate (NaN) is an error of its own kind: it is counted as wrong by PCK and left
out of the mean errors, whose ``n`` says how many entered. ``valid`` masks leave truth
keypoints out altogether (e.g. keypoints outside the image).

* Table 2.3: 2D error per keypoint, px, and mm at the keypoint's true depth, px * z / f (a
  pixel at depth z spans z / f in the plane parallel to the image); PCKb@alpha: an estimate
  is correct within alpha times the true bucket length (stick_bucket-bucket_tip) in the
  image, px (alpha = 0.5).
* Table 2.4: |L_est - L_true| / L_true, %, of each component's length (2D or 3D).
* Table 2.5: 3D error per joint, mm, after moving the estimate so that its cabin lies on the
  truth's (the seed aligns the boom foot: the cabin is not scored).
* Table 2.6: |error| of the bucket tip per axis X/Y/Z, mm, per group (view angle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.pose.constants import KEYPOINTS, SKELETON

COMPONENTS = ("boom", "stick", "bucket")
"""Names of the SKELETON bones, in its order."""
_BONES = tuple((KEYPOINTS.index(a), KEYPOINTS.index(b)) for a, b in SKELETON)
CABIN = KEYPOINTS.index("cabin")
BUCKET_TIP = KEYPOINTS.index("bucket_tip")
STICK_BUCKET = KEYPOINTS.index("stick_bucket")


def _nanmean(x: np.ndarray, axis=None) -> np.ndarray:
    """Mean over finite entries, NaN where there are none (no warning)."""
    x = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(x)
    n = ok.sum(axis=axis)
    s = np.where(ok, x, 0.0).sum(axis=axis)
    return np.divide(s, n, out=np.full(np.shape(s), np.nan), where=n > 0)


def _check(est: np.ndarray, truth: np.ndarray, dim: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    e, t = np.asarray(est, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    if e.shape != t.shape or e.ndim != 3 or e.shape[1] != len(KEYPOINTS) or (dim and e.shape[2] != dim):
        raise ValueError(f"estimate and truth must both be (N, {len(KEYPOINTS)}, {dim or 'D'}), "
                         f"got {e.shape} and {t.shape}")
    return e, t


def _mask(truth: np.ndarray, valid: np.ndarray | None) -> np.ndarray:
    ok = np.isfinite(truth).all(axis=-1)
    return ok if valid is None else ok & np.asarray(valid, dtype=bool)


@dataclass(frozen=True)
class Errors2D:
    """Table 2.3 and PCKb for one dataset."""

    px: np.ndarray
    """(K,) mean error per keypoint, px."""
    mm: np.ndarray
    """(K,) mean error per keypoint, mm at the keypoint's true depth."""
    px_all: float
    """Mean over all scored keypoints, px."""
    mm_all: float
    """Mean over all scored keypoints, mm."""
    pck: np.ndarray
    """(K,) PCKb@alpha per keypoint, %."""
    pck_all: float
    """PCKb@alpha over all scored keypoints, %."""
    n: np.ndarray
    """(K,) keypoints scored (truth valid); estimates missing among them count as wrong."""


def errors_px(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(N, K) Euclidean distance, px, of estimates (N, K, 2) from the truth (N, K, 2)."""
    e, t = _check(est, truth, 2)
    return np.linalg.norm(e - t, axis=-1)


def px_to_mm(err_px: np.ndarray, depth_m: np.ndarray, focal_px: float | np.ndarray) -> np.ndarray:
    """Pixel errors (N, K) to mm at depth z (N, K) m: err * z / f * 1000 (f (N,) or scalar, px)."""
    f = np.asarray(focal_px, dtype=np.float64)
    f = f[:, None] if f.ndim == 1 else f
    return np.asarray(err_px) * np.asarray(depth_m) / f * 1000.0


def pck_threshold(truth: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """(N,) px: alpha times the true bucket (stick_bucket-bucket_tip) length in each image."""
    t = np.asarray(truth, dtype=np.float64)
    return alpha * np.linalg.norm(t[:, STICK_BUCKET] - t[:, BUCKET_TIP], axis=-1)


def table_2_3(est: np.ndarray, truth: np.ndarray, depth_m: np.ndarray, focal_px: float | np.ndarray,
              valid: np.ndarray | None = None, alpha: float = 0.5) -> Errors2D:
    """Table 2.3 and PCKb@alpha.

    est, truth : (N, K, 2) px in the original image (est NaN where missing).
    depth_m    : (N, K) true depth of each keypoint along the optical axis, m.
    focal_px   : focal length, px (scalar or (N,); (fx + fy) / 2 for non-square pixels).
    valid      : optional (N, K) bool, truth keypoints to score.
    """
    e, t = _check(est, truth, 2)
    ok = _mask(t, valid)
    thr = pck_threshold(t, alpha)
    ok &= np.isfinite(thr)[:, None]
    err = np.where(ok, errors_px(e, t), np.nan)
    mm = px_to_mm(err, depth_m, focal_px)
    correct = np.where(ok, np.nan_to_num(err, nan=np.inf) <= thr[:, None], False)
    n = ok.sum(axis=0)
    pck = np.divide(correct.sum(axis=0) * 100.0, n, out=np.full(len(n), np.nan), where=n > 0)
    pck_all = float(correct.sum() * 100.0 / ok.sum()) if ok.any() else float("nan")
    return Errors2D(px=_nanmean(err, 0), mm=_nanmean(mm, 0), px_all=float(_nanmean(err)),
                    mm_all=float(_nanmean(mm)), pck=pck, pck_all=pck_all, n=n)


def component_lengths(kp: np.ndarray) -> np.ndarray:
    """(N, 3) lengths of boom, stick, bucket of keypoints (N, K, D), in their unit."""
    p = np.asarray(kp, dtype=np.float64)
    return np.stack([np.linalg.norm(p[:, a] - p[:, b], axis=-1) for a, b in _BONES], axis=1)


def table_2_4(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(3,) mean |L_est - L_true| / L_true of boom, stick, bucket, %; est, truth (N, K, D)."""
    e, t = _check(est, truth)
    le, lt = component_lengths(e), component_lengths(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(lt > 0, np.abs(le - lt) / lt * 100.0, np.nan)
    return _nanmean(rel, 0)


def cabin_aligned(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Estimates (N, K, 3) translated so each frame's cabin lies on the truth's cabin."""
    e, t = _check(est, truth, 3)
    return e - e[:, CABIN:CABIN + 1] + t[:, CABIN:CABIN + 1]


@dataclass(frozen=True)
class Errors3D:
    """Table 2.5 for one method."""

    mm: np.ndarray
    """(K,) mean 3D error per joint, mm; NaN for the cabin (aligned, not scored)."""
    mm_all: float
    """Mean over the scored joints (all but the cabin), mm."""
    n: np.ndarray
    """(K,) frames that entered each joint's mean."""


def table_2_5(est: np.ndarray, truth: np.ndarray, valid: np.ndarray | None = None) -> Errors3D:
    """Table 2.5: est, truth (N, K, 3) m -> cabin-aligned error per joint, mm."""
    e, t = _check(est, truth, 3)
    err = np.linalg.norm(cabin_aligned(e, t) - t, axis=-1) * 1000.0
    err = np.where(_mask(t, valid), err, np.nan)
    err[:, CABIN] = np.nan
    return Errors3D(mm=_nanmean(err, 0), mm_all=float(_nanmean(err)),
                    n=np.isfinite(err).sum(axis=0))


def bucket_xyz_error(est: np.ndarray, truth: np.ndarray, align_cabin: bool = True) -> np.ndarray:
    """(N, 3) |est - truth| of the bucket tip per axis X, Y, Z, mm; est, truth (N, K, 3) m.

    Give the points in the frame whose axes the table names (§2.6.2 reads X, Y in the ground
    plane and Z up: the machine base frame).
    """
    e, t = _check(est, truth, 3)
    if align_cabin:
        e = cabin_aligned(e, t)
    return np.abs(e[:, BUCKET_TIP] - t[:, BUCKET_TIP]) * 1000.0


def table_2_6(est: np.ndarray, truth: np.ndarray, groups, align_cabin: bool = True) -> dict:
    """Table 2.6: {group: (3,) mean bucket error X, Y, Z, mm}, groups (N,) labels (view angle)."""
    err = bucket_xyz_error(est, truth, align_cabin)
    g = np.asarray(groups)
    if g.shape != (len(err),):
        raise ValueError(f"groups must be one label per frame ({len(err)}), got shape {g.shape}")
    return {label.item() if hasattr(label, "item") else label: _nanmean(err[g == label], 0)
            for label in np.unique(g)}
