"""Demonstration alignment (§3.5.1): RDP simplification -> resampling to n points that keeps
the key points -> multivariate DTW onto a common reference.

API (stable; other stages and the experiment call it)
-----------------------------------------------------
align_demos(demos, epsilon=0.002, n=1500, *, rot_scale=0.5, window=0.25, smooth=5,
            names=None) -> AlignResult
    demos : list of (N_i, 7) arrays, columns x, y, z [m] and qx, qy, qz, qw, one frame; any
            N_i >= 2 (shorter than n is resampled up, longer down).
    AlignResult.aligned : (M, n, 7); point k of every demo is the same phase of the task.
rdp_mask(points, epsilon) -> (N,) bool       key points, same result as ``rdp.rdp(..., algo='iter',
                                             return_mask=True)`` but vectorised per tree level
rdp_tree(points, epsilon) -> (mask, dev, parent)  the same, with each key point's split deviation
                                             and the key point whose split made its segment
cap_keys(mask, dev, parent, n) -> (mask, tol) at most n key points: the endpoints and RDP's
                                             splits taken largest deviation first
resample_keep_keys(demo, mask, n, rot_scale) -> (n, 7) points on the simplified polyline
resample_demo(demo, epsilon, n) -> (n, 7)     RDP (capped) + resampling of one demo
warp_onto(reference, demo) -> (n, 7)          DTW of one resampled demo onto a reference phase
validate_demo(demo, name, min_poses=2)       ValueError naming the demo and the bad field;
                                             returns the demo with unit quaternions

Key points beyond n. A noisy, high-rate recording can leave RDP more key points than n
(1 mm of noise against epsilon = 2 mm keeps a third or more of the samples). Then the n most
significant are kept: the endpoints and RDP's splits in best-first order (always the pending
split of largest deviation next, so every kept point's parent split is kept too). The demo is
then simplified to a looser tolerance than epsilon; AlignResult says by how much
(``keypoints_dropped``, ``tolerance``). Demos with at most n key points are untouched.

Short demos (N < n) are resampled up on their RDP polyline like any other: the key points
stay samples, the new points lie on the straight segments between them (slerp in
orientation), so a short demo is simplified to the same tolerance as a long one.

Orientation rides along with position: RDP and DTW run in the feature space
[x, y, z, rot_scale * q] (q sign-continuous), and every new sample takes the slerp of its
neighbours' quaternions at the same fraction as its position. ``rot_scale`` (m) is how far a
unit of quaternion distance counts; 0 aligns on position alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.lfd import quat as Q
from cbtools.lfd.checks import MIN_QUAT_NORM, POSE_FIELDS


@dataclass(frozen=True)
class AlignResult:
    aligned: np.ndarray
    """(M, n, 7) aligned demos, xyz [m] + quaternion xyzw, in the input frame."""
    resampled: np.ndarray
    """(M, n, 7) demos after RDP + resampling, before DTW."""
    keypoints: tuple[np.ndarray, ...]
    """Per demo, the raw sample indices kept as key points (RDP's, capped at n)."""
    reference: int
    """Index of the demo the others were warped onto."""
    dtw_distance: np.ndarray
    """(M,) multivariate DTW distance of each demo to the reference (0 for itself)."""
    keypoints_dropped: np.ndarray
    """(M,) int: RDP key points left out of each demo to keep n (0 where RDP kept <= n)."""
    tolerance: np.ndarray
    """(M,) the tolerance each demo was simplified to: every raw sample lies within this
    feature-space distance (m) of the line through its segment of the key-point polyline;
    epsilon, or the larger deviation left where key points were dropped."""


def validate_demo(demo: np.ndarray, name: str, min_poses: int = 2) -> np.ndarray:
    """Check one raw demo (N, 7); return it as float with unit quaternions.

    ValueError naming the demo and the problem for a wrong shape, fewer than ``min_poses``
    poses, a NaN / infinite value or a quaternion too short to normalise (the same rules as
    `cbtools.lfd.checks.checked_poses`); any other quaternion is normalised.
    """
    a = np.array(demo, dtype=float)
    if a.ndim != 2 or a.shape[1] != 7:
        raise ValueError(f"{name}: expected (N, 7) poses x,y,z,qx,qy,qz,qw, got shape {a.shape}")
    need = max(int(min_poses), 2)
    if len(a) < need:
        raise ValueError(f"{name}: has {len(a)} poses; expected at least {need} "
                         "(a start and an end)")
    bad = ~np.isfinite(a)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise ValueError(f"{name}: {POSE_FIELDS[col]} of pose {row} is {a[row, col]}; "
                         "expected a finite number")
    norms = np.linalg.norm(a[:, 3:], axis=1)
    small = norms < MIN_QUAT_NORM
    if small.any():
        row = int(np.argmax(small))
        raise ValueError(f"{name}: orientation of pose {row} has norm {norms[row]:.3g}; "
                         f"expected a quaternion that can be normalised (norm >= {MIN_QUAT_NORM:g})")
    a[:, 3:] /= norms[:, None]
    return a


def rdp_mask(points: np.ndarray, epsilon: float) -> np.ndarray:
    """Ramer–Douglas–Peucker key points of a polyline (N, D), D any.

    The ``rdp`` package calls a Python distance function per point (seconds on 6,000-point
    demos); here each level of the split tree is one vectorised pass over all points, which
    gives the same split points because segments are independent.
    """
    return rdp_tree(points, epsilon)[0]


def rdp_tree(points: np.ndarray, epsilon: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`rdp_mask` with its split tree: (keep (N,) bool, dev (N,), parent (N,) int).

    For each interior key point, ``dev`` is its distance to the line of the segment it split
    (the segment's largest) and ``parent`` the key point whose split made that segment (-1
    for the first split, of the whole polyline); both are nan / -1 elsewhere.
    """
    p = np.asarray(points, dtype=float)
    n = len(p)
    keep = np.zeros(n, dtype=bool)
    dev = np.full(n, np.nan)
    parent = np.full(n, -1, dtype=int)
    keep[[0, n - 1]] = True
    if n < 3:
        return keep, dev, parent
    open_segs = np.array([[0, n - 1, -1]])  # start, end, the split point that made it
    while len(open_segs):
        starts, ends, made_by = open_segs[:, 0], open_segs[:, 1], open_segs[:, 2]
        lengths = ends - starts - 1  # interior points per segment
        has = lengths > 0
        starts, ends, made_by, lengths = starts[has], ends[has], made_by[has], lengths[has]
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
        dev[mid] = dmax[s_idx]
        parent[mid] = made_by[s_idx]
        open_segs = np.concatenate([np.stack([starts[s_idx], mid, mid], 1),
                                    np.stack([mid, ends[s_idx], mid], 1)])
    return keep, dev, parent


def cap_keys(mask: np.ndarray, dev: np.ndarray, parent: np.ndarray, n: int,
             epsilon: float = 0.0) -> tuple[np.ndarray, float]:
    """At most n of RDP's key points (from `rdp_tree`), the most significant ones.

    The endpoints, then RDP's splits best first: the pending split of largest deviation is
    taken next, and taking it makes its two segments' splits pending. So the result is what
    RDP would keep if it stopped after n - 2 splits, splitting the worst segment first; it is
    ``mask`` itself when that has at most n points. Returns (mask, tolerance): every point
    lies within ``tolerance`` of the capped polyline's segment lines (``epsilon`` when
    nothing was dropped).
    """
    mask = np.asarray(mask, dtype=bool)
    if int(mask.sum()) <= n:
        return mask, float(epsilon)
    import heapq

    splits = np.flatnonzero(mask & ~np.isnan(dev))
    children: dict[int, list[int]] = {}
    for c in splits:
        children.setdefault(int(parent[c]), []).append(int(c))
    out = np.zeros(len(mask), dtype=bool)
    out[[0, len(mask) - 1]] = True
    heap = [(-float(dev[c]), c) for c in children.get(-1, [])]
    heapq.heapify(heap)
    for _ in range(max(n - 2, 0)):
        if not heap:
            break
        _, c = heapq.heappop(heap)
        out[c] = True
        for ch in children.get(c, []):
            heapq.heappush(heap, (-float(dev[ch]), ch))
    return out, max(float(epsilon), -heap[0][0] if heap else 0.0)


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
    if k > n:  # callers cap first (cap_keys)
        raise ValueError(f"{k} key points do not fit in {n} samples; cap them first (cap_keys)")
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
    d = validate_demo(demo, name)
    d[:, 3:] = Q.sign_continuous(d[:, 3:])
    if q_ref is not None and np.dot(d[0, 3:], q_ref) < 0:
        d[:, 3:] *= -1.0
    return _simplify(d, epsilon, n, rot_scale, name)[0]


def _simplify(d: np.ndarray, epsilon: float, n: int, rot_scale: float,
              name: str) -> tuple[np.ndarray, np.ndarray, int, float]:
    """RDP (capped at n key points) + resampling of one checked, sign-continuous demo:
    (resampled (n, 7), key point indices, key points dropped, tolerance)."""
    mask, dev, parent = rdp_tree(_features(d, rot_scale), epsilon)
    capped, tol = cap_keys(mask, dev, parent, n, epsilon)
    try:
        out = resample_keep_keys(d, capped, n, rot_scale)
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None
    return out, np.flatnonzero(capped), int(mask.sum() - capped.sum()), tol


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
    clean = [validate_demo(d, nm) for d, nm in zip(demos, names)]
    # One quaternion hemisphere for all: continuous within each demo, demo starts agree.
    q_ref = Q.sign_continuous(clean[0][:, 3:])[0]
    for d in clean:
        d[:, 3:] = Q.sign_continuous(d[:, 3:])
        if np.dot(d[0, 3:], q_ref) < 0:
            d[:, 3:] *= -1.0

    keys, resampled, dropped, tol = [], [], [], []
    for d, nm in zip(clean, names):
        r, k, drop, t = _simplify(d, epsilon, n, rot_scale, nm)
        resampled.append(r)
        keys.append(k)
        dropped.append(drop)
        tol.append(t)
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
                       reference=ref, dtw_distance=dist,
                       keypoints_dropped=np.asarray(dropped, dtype=int),
                       tolerance=np.asarray(tol, dtype=float))
