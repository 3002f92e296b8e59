"""RDP, resampling and DTW alignment (cbtools.lfd.align.align) against rdp, dtaidistance and
demos with a known common phase."""

import numpy as np
import pytest
import rdp
from dtaidistance import dtw_ndim

from cbtools.lfd import quat as Q
from cbtools.lfd.align.align import (
    align_demos,
    cap_keys,
    rdp_mask,
    rdp_tree,
    resample_keep_keys,
    validate_demo,
    warp_onto,
)

from lfd_synth import insertion_demos


@pytest.mark.parametrize("eps", [0.001, 0.01, 0.05])
def test_rdp_mask_matches_rdp_package_3d(eps):
    rng = np.random.default_rng(1)
    for _ in range(3):
        p = np.cumsum(rng.normal(size=(600, 3)), axis=0) * 0.01
        assert np.array_equal(rdp_mask(p, eps), rdp.rdp(p, eps, algo="iter", return_mask=True))


def test_rdp_mask_matches_rdp_package_7d():
    def pldist_nd(point, start, end):
        d = end - start
        if not np.any(d):
            return np.linalg.norm(point - start)
        t = np.dot(point - start, d) / np.dot(d, d)
        return np.linalg.norm(point - start - t * d)

    p = np.cumsum(np.random.default_rng(2).normal(size=(300, 7)), axis=0) * 0.01
    ref = rdp.rdp(p, 0.02, dist=pldist_nd, algo="iter", return_mask=True)
    assert np.array_equal(rdp_mask(p, 0.02), ref)


def test_resample_keeps_key_points_and_count():
    d = insertion_demos(1)[0]
    mask = rdp_mask(d[:, :3], 0.002)
    out = resample_keep_keys(d, mask, 300, 0.0)
    assert out.shape == (300, 7)
    for k in d[mask]:  # every key point is one of the samples, exactly
        assert np.min(np.linalg.norm(out - k, axis=1)) < 1e-12
    assert np.allclose(np.linalg.norm(out[:, 3:], axis=1), 1.0)
    assert np.all(np.linalg.norm(np.diff(out[:, :3], axis=0), axis=1) < 0.02)  # no gaps


def test_aligned_demos_share_phase():
    demos = insertion_demos(4)
    res = align_demos(demos, epsilon=0.001, n=200)
    assert res.aligned.shape == (4, 200, 7)
    # The demos share their key poses (up to a few mm); at the same phase k they must be
    # close, far closer than the same raw fraction of each recording is.
    ref = res.aligned[res.reference]
    gap_aligned = np.linalg.norm(res.aligned[..., :3] - ref[..., :3], axis=2).max(axis=0)
    raw = np.stack([d[np.linspace(0, len(d) - 1, 200).round().astype(int)] for d in demos])
    gap_raw = np.linalg.norm(raw[..., :3] - raw[res.reference, :, :3], axis=2).max(axis=0)
    assert np.median(gap_aligned) < 0.05 and np.median(gap_aligned) < 0.5 * np.median(gap_raw)
    # Ends line up with ends; orientation is unit and continuous.
    assert np.allclose(res.aligned[:, -1, :3], [d[-1, :3] for d in demos])
    assert np.allclose(np.linalg.norm(res.aligned[..., 3:], axis=2), 1.0)
    assert np.degrees(Q.angle_between(res.aligned[:, 1:, 3:], res.aligned[:, :-1, 3:])).max() < 5


def test_dtw_distance_matches_dtaidistance():
    demos = insertion_demos(3)
    res = align_demos(demos, epsilon=0.001, n=150, rot_scale=0.0, window=0.25)
    ref = res.resampled[res.reference, :, :3]
    for i in range(3):
        if i != res.reference:
            want = dtw_ndim.distance(ref, res.resampled[i, :, :3], window=38, use_c=True)
            assert res.dtw_distance[i] == pytest.approx(want, rel=1e-9)


def test_orientation_sign_does_not_matter():
    demos = insertion_demos(3)
    flipped = [d.copy() for d in demos]
    flipped[1][::2, 3:] *= -1  # q and -q are one rotation: every other sample flipped
    a = align_demos(demos, epsilon=0.001, n=120).aligned
    b = align_demos(flipped, epsilon=0.001, n=120).aligned
    assert np.allclose(a[..., :3], b[..., :3])
    assert np.degrees(Q.angle_between(a[..., 3:], b[..., 3:])).max() < 1e-6


def test_warp_onto_reference_phase():
    demos = insertion_demos(3)
    res = align_demos(demos, epsilon=0.001, n=150)
    other = (res.reference + 1) % 3
    out = warp_onto(res.aligned[res.reference], res.resampled[other])
    assert out.shape == (150, 7)
    assert np.allclose(out, res.aligned[other])  # the same warp align_demos made


@pytest.mark.parametrize("bad, match", [
    ("nan", r"demo 1: position\.y of pose 7 is nan"),
    ("inf", r"demo 1: orientation\.w of pose 3 is inf"),
    ("zero-quaternion", r"demo 1: orientation of pose 5 has norm 0; expected a quaternion"),
    ("one-pose", r"demo 1: has 1 poses; expected at least 2"),
])
def test_bad_demo_is_named(bad, match):
    demos = insertion_demos(2)
    d = demos[1]
    if bad == "nan":
        d[7, 1] = np.nan
    elif bad == "inf":
        d[3, 6] = np.inf
    elif bad == "zero-quaternion":
        d[5, 3:] = 0.0
    else:
        demos[1] = d[:1]
    with pytest.raises(ValueError, match=match):
        align_demos(demos, epsilon=0.001, n=100)


def test_non_unit_quaternions_are_normalised():
    """As checked_poses does: a quaternion that can be normalised is, not refused."""
    demos = insertion_demos(2)
    scaled = [d.copy() for d in demos]
    scaled[1][:, 3:] *= np.linspace(0.5, 3.0, len(scaled[1]))[:, None]
    scaled[0][5, 3:] *= 2.0
    a = align_demos(demos, epsilon=0.001, n=100)
    b = align_demos(scaled, epsilon=0.001, n=100)
    assert np.allclose(a.aligned, b.aligned, atol=1e-12)
    assert np.allclose(validate_demo(scaled[1], "x")[:, 3:], demos[1][:, 3:])


def test_short_demo_is_resampled_up():
    """A demo with fewer poses than n: its key points kept, new points on its polyline."""
    demos = insertion_demos(2, n_raw=(500, 60))
    res = align_demos(demos, epsilon=0.001, n=100)
    assert res.aligned.shape == (2, 100, 7) and not res.keypoints_dropped.any()
    short, keys = demos[1], res.keypoints[1]
    for k in short[keys]:
        assert np.min(np.linalg.norm(res.resampled[1, :, :3] - k[:3], axis=1)) < 1e-12
    assert np.allclose(res.resampled[1, [0, -1], :3], short[[0, -1], :3])


def test_fewer_than_two_demos():
    with pytest.raises(ValueError, match="at least two demonstrations, got 1"):
        align_demos(insertion_demos(1), n=100)


def test_too_many_key_points_are_capped():
    """epsilon 0 keeps every corner: more key points than n are capped, not refused."""
    d = insertion_demos(2)
    full = [rdp_mask(np.hstack([x[:, :3], 0.5 * Q.sign_continuous(x[:, 3:])]), 0.0) for x in d]
    res = align_demos(d, epsilon=0.0, n=10)
    assert res.aligned.shape == (2, 10, 7)
    for x, m, k, drop, tol in zip(d, full, res.keypoints, res.keypoints_dropped, res.tolerance):
        assert len(k) == 10 and k[0] == 0 and k[-1] == len(x) - 1
        assert m[k].all() and drop == m.sum() - 10 and tol > 0.0
    # The same demos at a larger n keep a superset: capping takes splits in one fixed order.
    res20 = align_demos(d, epsilon=0.0, n=20)
    assert all(np.isin(k10, k20).all() for k10, k20 in zip(res.keypoints, res20.keypoints))


def _line_dist(p, mask):
    """Distance of every point to the line through its enclosing pair of key points."""
    keys = np.flatnonzero(mask)
    j = np.clip(np.searchsorted(keys, np.arange(len(p)), side="right") - 1, 0, len(keys) - 2)
    a, b = p[keys[j]], p[keys[j + 1]]
    ab, ap = b - a, p - a
    t = np.einsum("ij,ij->i", ap, ab) / np.einsum("ij,ij->i", ab, ab)
    return np.linalg.norm(ap - t[:, None] * ab, axis=1)


def _best_first(p, eps, n):
    """Reference: RDP splitting the segment of largest deviation first, n - 2 times."""
    keep = {0, len(p) - 1}

    def worst(i, j):
        if j - i < 2:
            return None
        a, b = p[i], p[j]
        ab = b - a
        q = p[i + 1:j] - a
        d = np.linalg.norm(q - np.outer(q @ ab / (ab @ ab), ab), axis=1)
        k = int(np.argmax(d))
        return (d[k], i + 1 + k, i, j) if d[k] > eps else None

    pending = [w for w in [worst(0, len(p) - 1)] if w]
    while pending and len(keep) < n:
        pending.sort(key=lambda w: (-w[0], w[1]))
        _, k, i, j = pending.pop(0)
        keep.add(k)
        pending += [w for w in (worst(i, k), worst(k, j)) if w]
    out = np.zeros(len(p), dtype=bool)
    out[sorted(keep)] = True
    return out, max([w[0] for w in pending], default=eps)


@pytest.mark.parametrize("n", [2, 3, 17, 60, 1000])
def test_cap_keys_is_best_first_rdp(n):
    rng = np.random.default_rng(4)
    p = np.cumsum(rng.normal(size=(400, 3)), axis=0) * 0.01
    eps = 0.005
    mask, dev, parent = rdp_tree(p, eps)
    assert np.array_equal(mask, rdp_mask(p, eps))
    capped, tol = cap_keys(mask, dev, parent, n, eps)
    want, want_tol = _best_first(p, eps, n)
    assert np.array_equal(capped, want)
    assert capped.sum() == min(n, mask.sum()) and (capped <= mask).all()
    assert tol == pytest.approx(want_tol)
    # Every sample lies within tol of the capped polyline's segment lines, and one at tol.
    d = _line_dist(p, capped)
    assert d.max() <= tol + 1e-12
    if capped.sum() < mask.sum():
        assert d.max() == pytest.approx(tol)


def test_cap_keys_leaves_small_masks_alone():
    p = np.cumsum(np.random.default_rng(6).normal(size=(300, 3)), axis=0) * 0.01
    mask, dev, parent = rdp_tree(p, 0.01)
    capped, tol = cap_keys(mask, dev, parent, int(mask.sum()), 0.01)
    assert capped is mask or np.array_equal(capped, mask)
    assert tol == 0.01


def test_validate_demo_shape():
    with pytest.raises(ValueError, match=r"expected \(N, 7\)"):
        validate_demo(np.zeros((10, 3)), "x", 2)
