"""Demonstration alignment (§3.5.1): RDP simplification -> resampling to n points that keeps
the key points -> multivariate DTW onto a common reference.

API (stable; other stages and the experiment call it)
-----------------------------------------------------
align_demos(demos, epsilon=0.002, n=1500, *, rot_scale=0.5, window=0.25, smooth=5,
            names=None) -> AlignResult
    demos : list of (N_i, 7) arrays, columns x, y, z [m] and qx, qy, qz, qw (unit), one frame.
    AlignResult.aligned : (M, n, 7); point k of every demo is the same phase of the task.
rdp_mask(points, epsilon) -> (N,) bool       key points, same result as ``rdp.rdp(..., algo='iter',
                                             return_mask=True)`` but vectorised per tree level
resample_keep_keys(demo, mask, n, rot_scale) -> (n, 7) points on the simplified polyline
resample_demo(demo, epsilon, n) -> (n, 7)     RDP + resampling of one demo
warp_onto(reference, demo) -> (n, 7)          DTW of one resampled demo onto a reference phase
validate_demo(demo, name, n)                 ValueError naming the demo and the bad field

Orientation rides along with position: RDP and DTW run in the feature space
[x, y, z, rot_scale * q] (q sign-continuous), and every new sample takes the slerp of its
neighbours' quaternions at the same fraction as its position. ``rot_scale`` (m) is how far a
unit of quaternion distance counts; 0 aligns on position alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.lfd import quat as Q

UNIT_TOL = 1e-3  # |‖q‖ - 1| above this is a non-unit quaternion, not rounding


@dataclass(frozen=True)
class AlignResult:
    aligned: np.ndarray
    """(M, n, 7) aligned demos, xyz [m] + quaternion xyzw, in the input frame."""
    resampled: np.ndarray
    """(M, n, 7) demos after RDP + resampling, before DTW."""
    keypoints: tuple[np.ndarray, ...]
    """Per demo, the raw sample indices RDP kept."""
    reference: int
    """Index of the demo the others were warped onto."""
    dtw_distance: np.ndarray
    """(M,) multivariate DTW distance of each demo to the reference (0 for itself)."""


def validate_demo(demo: np.ndarray, name: str, n: int) -> np.ndarray:
    """Check one raw demo (N, 7); return it as float. Raises ValueError naming the problem."""
    a = np.asarray(demo, dtype=float)
    if a.ndim != 2 or a.shape[1] != 7:
        raise ValueError(f"{name}: expected (N, 7) poses x,y,z,qx,qy,qz,qw, got shape {a.shape}")
    if len(a) < max(n, 2):
        raise ValueError(f"{name}: has {len(a)} poses; --n {n} needs at least {max(n, 2)}")
    bad = ~np.isfinite(a)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        field = ["position.x", "position.y", "position.z",
                 "orientation.x", "orientation.y", "orientation.z", "orientation.w"][col]
        raise ValueError(f"{name}: {field} of pose {row} is {a[row, col]}; expected a finite number")
    norms = np.linalg.norm(a[:, 3:], axis=1)
    off = np.abs(norms - 1.0) > UNIT_TOL
    if off.any():
        row = int(np.argmax(off))
        raise ValueError(f"{name}: orientation of pose {row} has norm {norms[row]:.6f}; "
                         f"expected a unit quaternion (within {UNIT_TOL})")
    a[:, 3:] /= norms[:, None]
    return a


def rdp_mask(points: np.ndarray, epsilon: float) -> np.ndarray:
    """Ramer–Douglas–Peucker key points of a polyline (N, D), D any.

    The ``rdp`` package calls a Python distance function per point (seconds on 6,000-point
    demos); here each level of the split tree is one vectorised pass over all points, which
    gives the same split points because segments are independent.
    """
    p = np.asarray(points, dtype=float)
    n = len(p)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    if n < 3:
        return keep
    open_segs = np.array([[0, n - 1]])
    while len(open_segs):
        starts, ends = open_segs[:, 0], open_segs[:, 1]
        lengths = ends - starts - 1  # interior points per segment
        has = lengths > 0
        starts, ends, lengths = starts[has], ends[has], lengths[has]
        if not len(starts):
            break
        seg = np.repeat(np.arange(len(starts)), lengths)
        offs = np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)
        idx = np.repeat(starts, lengths) + 1 + offs
        a, b = p[starts][seg], p[ends][seg]
        ab = b - a
        ap = p[idx] - a
        ab2 = np.einsum("ij,ij->i", ab, ab)
        t = np.where(ab2 > 0, np.einsum("ij,ij->i", ap, ab) / np.where(ab2 > 0, ab2, 1.0), 0.0)
        d = np.linalg.norm(ap - t[:, None] * ab, axis=1)  # distance to the infinite line
        bounds = np.cumsum(lengths) - lengths
        dmax = np.maximum.reduceat(d, bounds)
        split = dmax > epsilon
        if not split.any():
            break
        # First index reaching the maximum in each splitting segment (as rdp's strict '>').
        is_max = d == dmax[seg]
        first = np.full(len(starts), -1)
        cand = np.flatnonzero(is_max & split[seg])
        order = np.unique(seg[cand], return_index=True)
        first[order[0]] = idx[cand[order[1]]]
        s_idx = np.flatnonzero(split)
        mid = first[s_idx]
        keep[mid] = True
        open_segs = np.concatenate([np.stack([starts[s_idx], mid], 1),
                                    np.stack([mid, ends[s_idx]], 1)])
    return keep


def _features(demo: np.ndarray, rot_scale: float) -> np.ndarray:
    return np.hstack([demo[:, :3], rot_scale * demo[:, 3:]]) if rot_scale > 0 else demo[:, :3]


def resample_keep_keys(demo: np.ndarray, mask: np.ndarray, n: int, rot_scale: float) -> np.ndarray:
    """Resample a demo (N, 7) to n points on its RDP polyline, keeping every key point.

    The n - K new points are shared among the K - 1 segments in proportion to their length in
    feature space (largest remainder), evenly spaced inside each; positions interpolate
    linearly and orientations by slerp at the same fraction.
    """
    keys = np.flatnonzero(mask)
    k = len(keys)
    if k > n:
        raise ValueError(f"RDP keeps {k} key points, more than --n {n}; raise --n or --epsilon")
    kp = demo[keys]
    f = _features(kp, rot_scale)
    seg_len = np.linalg.norm(np.diff(f, axis=0), axis=1)
    total = seg_len.sum()
    if total <= 0:
        raise ValueError("the demonstration never moves")
    quota = (n - k) * seg_len / total
    extra = np.floor(quota).astype(int)
    rest = (n - k) - extra.sum()
    extra[np.argsort(-(quota - extra), kind="stable")[:rest]] += 1
    # Per segment j: its start key point, then extra[j] interior points.
    per = extra + 1
    seg = np.repeat(np.arange(k - 1), per)
    pos_in = np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)
    u = pos_in / per[seg]
    out = np.empty((n, 7))
    out[:-1, :3] = kp[seg, :3] + u[:, None] * (kp[seg + 1, :3] - kp[seg, :3])
    out[:-1, 3:] = Q.slerp(kp[seg, 3:], kp[seg + 1, 3:], u)
    out[-1] = kp[-1]
    return out


def _interp_demo(demo: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Demo (N, 7) at fractional indices idx (K,): linear position, slerp orientation."""
    idx = np.clip(idx, 0, len(demo) - 1)
    i0 = np.minimum(np.floor(idx).astype(int), len(demo) - 2)
    u = idx - i0
    pos = demo[i0, :3] + u[:, None] * (demo[i0 + 1, :3] - demo[i0, :3])
    return np.hstack([pos, Q.slerp(demo[i0, 3:], demo[i0 + 1, 3:], u)])


def warp_index(path: list[tuple[int, int]], n_ref: int, smooth: int) -> np.ndarray:
    """Fractional index of the warped series for each reference index (monotone)."""
    p = np.asarray(path)
    sums = np.bincount(p[:, 0], weights=p[:, 1], minlength=n_ref)
    counts = np.bincount(p[:, 0], minlength=n_ref)
    idx = sums / counts
    if smooth > 1:
        # A moving average of a monotone sequence is monotone; it breaks DTW's flat runs.
        half = smooth // 2
        padded = np.pad(idx, half, mode="edge")
        idx = np.convolve(padded, np.ones(2 * half + 1) / (2 * half + 1), mode="valid")
        idx[0], idx[-1] = 0.0, p[:, 1].max()
    return idx


def _warp_onto(ref_feat: np.ndarray, demo: np.ndarray, feat: np.ndarray, window: float,
               smooth: int) -> tuple[np.ndarray, float]:
    """DTW (dtaidistance, multivariate, C) of feat onto ref_feat; demo resampled to the ref."""
    from dtaidistance import dtw_ndim

    n = len(ref_feat)
    kw = {"use_c": True}
    if window > 0:
        kw["window"] = max(2, int(np.ceil(window * max(n, len(feat)))))
    path = dtw_ndim.warping_path(ref_feat, feat, **kw)
    pa = np.asarray(path)
    d = feat[pa[:, 1]] - ref_feat[pa[:, 0]]
    return _interp_demo(demo, warp_index(path, n, smooth)), float(np.sqrt(np.sum(d * d)))


def resample_demo(demo: np.ndarray, epsilon: float, n: int, *, rot_scale: float = 0.5,
                  name: str = "demo", q_ref: np.ndarray | None = None) -> np.ndarray:
    """One raw demo (N, 7) -> RDP -> n points keeping the key points, (n, 7).

    Quaternions are made sign-continuous, in the hemisphere of ``q_ref`` (4,) if given.
    """
    d = validate_demo(demo, name, n)
    d[:, 3:] = Q.sign_continuous(d[:, 3:])
    if q_ref is not None and np.dot(d[0, 3:], q_ref) < 0:
        d[:, 3:] *= -1.0
    try:
        return resample_keep_keys(d, rdp_mask(_features(d, rot_scale), epsilon), n, rot_scale)
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None


def warp_onto(reference: np.ndarray, demo: np.ndarray, *, rot_scale: float = 0.5,
              window: float = 0.25, smooth: int = 5) -> np.ndarray:
    """DTW of a resampled demo (N, 7) onto a reference (n, 7): point k of the result is the
    reference's phase k, (n, 7)."""
    ref = np.array(reference, dtype=float)
    d = np.array(demo, dtype=float)
    d[:, 3:] = Q.sign_continuous(d[:, 3:])
    ref[:, 3:] = Q.sign_align(Q.sign_continuous(ref[:, 3:]), d[0, 3:])
    out, _ = _warp_onto(_features(ref, rot_scale), d, _features(d, rot_scale), window, smooth)
    return out


def align_demos(demos: list[np.ndarray], epsilon: float = 0.002, n: int = 1500, *,
                rot_scale: float = 0.5, window: float = 0.25, smooth: int = 5,
                names: list[str] | None = None) -> AlignResult:
    """RDP -> resample -> DTW (§3.5.1). See the module docstring for shapes and units."""
    names = names or [f"demo {i}" for i in range(len(demos))]
    if len(demos) < 2:
        raise ValueError(f"need at least two demonstrations, got {len(demos)}"
                         + (f" ({', '.join(names)})" if demos else ""))
    if epsilon < 0:
        raise ValueError(f"--epsilon must be >= 0, got {epsilon}")
    if n < 2:
        raise ValueError(f"--n must be >= 2, got {n}")
    clean = [validate_demo(d, nm, n) for d, nm in zip(demos, names)]
    # One quaternion hemisphere for all: continuous within each demo, demo starts agree.
    q_ref = Q.sign_continuous(clean[0][:, 3:])[0]
    for d in clean:
        d[:, 3:] = Q.sign_continuous(d[:, 3:])
        if np.dot(d[0, 3:], q_ref) < 0:
            d[:, 3:] *= -1.0

    keys, resampled = [], []
    for d, nm in zip(clean, names):
        m = rdp_mask(_features(d, rot_scale), epsilon)
        try:
            resampled.append(resample_keep_keys(d, m, n, rot_scale))
        except ValueError as e:
            raise ValueError(f"{nm}: {e}") from None
        keys.append(np.flatnonzero(m))
    res = np.stack(resampled)

    # Reference: the demo nearest the arc-length mean, so it is a real, typical motion.
    feats = np.stack([_features(r, rot_scale) for r in res])
    mean = feats.mean(axis=0)
    ref = int(np.argmin(np.linalg.norm(feats - mean, axis=2).sum(axis=1)))
    aligned = np.empty_like(res)
    dist = np.zeros(len(res))
    for i, f in enumerate(feats):
        if i == ref:
            aligned[i] = res[i]
            continue
        aligned[i], dist[i] = _warp_onto(feats[ref], res[i], f, window, smooth)
    return AlignResult(aligned=aligned, resampled=res, keypoints=tuple(keys),
                       reference=ref, dtw_distance=dist)
