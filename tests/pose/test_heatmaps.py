"""Heatmap targets and decoding: sub-pixel round trip, DARK against the plain arg-max."""

import numpy as np
import pytest

from cbtools.pose.hourglass.heatmaps import decode, render


def _positions(n, size, rng, margin=3.0):
    return rng.uniform(margin, size - 1 - margin, size=(n, 2))


def test_render_peak_and_shape():
    hm = render(np.array([[[10.0, 5.0], [np.nan, 1.0]]]), 32, sigma=1.0)
    assert hm.shape == (1, 2, 32, 32) and hm.dtype == np.float32
    assert hm[0, 0, 5, 10] == pytest.approx(1.0)
    # one pixel away: exp(-1 / 2)
    assert hm[0, 0, 5, 11] == pytest.approx(np.exp(-0.5), rel=1e-6)
    assert hm[0, 0, 6, 10] == pytest.approx(np.exp(-0.5), rel=1e-6)
    assert not hm[0, 1].any()  # NaN keypoint: empty map


def test_render_valid_mask_and_rectangular():
    hm = render(np.array([[3.0, 4.0], [5.0, 6.0]]), (20, 30), valid=np.array([True, False]))
    assert hm.shape == (2, 20, 30)
    assert hm[0].max() == pytest.approx(1.0) and not hm[1].any()


@pytest.mark.parametrize("sigma", [1.0, 2.0])
def test_dark_round_trip_within_a_tenth_of_a_pixel(sigma):
    rng = np.random.default_rng(0)
    pts = _positions(200, 32, rng)
    dec = decode(render(pts[:, None], 32, sigma=sigma)[:, 0], method="dark", blur_sigma=1.0)
    err = np.linalg.norm(dec.points - pts, axis=1)
    assert err.max() < 0.1
    assert np.allclose(dec.score, np.exp(-np.sum((pts - np.round(pts)) ** 2, 1) / (2 * sigma**2)), atol=1e-6)


def test_dark_without_blur_is_exact_on_a_gaussian():
    rng = np.random.default_rng(1)
    pts = _positions(50, 64, rng)
    dec = decode(render(pts, 64, sigma=1.0), method="dark", blur_sigma=0.0)
    assert np.abs(dec.points - pts).max() < 1e-6


def test_dark_beats_quarter_beats_argmax():
    rng = np.random.default_rng(2)
    pts = _positions(300, 32, rng)
    hm = render(pts, 32, sigma=1.0)
    hm += rng.normal(0, 0.01, hm.shape).astype(np.float32)  # a network is not exact
    err = {m: np.linalg.norm(decode(hm, method=m).points - pts, axis=1).mean()
           for m in ("argmax", "quarter", "dark")}
    # uniform sub-pixel offsets: argmax ~0.38 px mean, the quarter shift ~0.2 px
    assert err["dark"] < 0.1 < err["quarter"] < err["argmax"]
    assert err["dark"] < err["argmax"] / 3


def test_quarter_shift_direction():
    hm = render(np.array([[10.3, 7.8]]), 32)
    p = decode(hm, method="quarter").points[0]
    assert p.tolist() == [10.25, 7.75]
    assert decode(hm, method="argmax").points[0].tolist() == [10.0, 8.0]


def test_edge_peak_and_nonfinite_heatmap():
    hm = np.zeros((3, 16, 16))
    hm[0, 0, 0] = 1.0                 # at the corner: no neighbours on two sides
    hm[1, 5, 5] = np.nan              # a diverged output
    hm[2] = render(np.array([15.0, 8.0]), 16)  # on the right edge
    dec = decode(hm)
    assert dec.points[0].tolist() == [0.0, 0.0]
    assert np.isnan(dec.points[1]).all() and np.isnan(dec.score[1])
    assert np.abs(dec.points[2] - [15.0, 8.0]).max() < 0.3
    assert dec.score[0] == 1.0


def test_negative_heatmaps_still_decode():
    pts = np.array([[12.4, 20.7]])
    hm = render(pts, 32) - 0.05  # network outputs dip below zero away from the peak
    assert np.abs(decode(hm).points - pts).max() < 0.15


def test_bad_arguments():
    with pytest.raises(ValueError, match="method"):
        decode(np.zeros((1, 4, 4)), method="soft")
    with pytest.raises(ValueError, match="sigma"):
        render(np.zeros((1, 2)), 8, sigma=0.0)
