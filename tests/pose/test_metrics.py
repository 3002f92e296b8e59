"""Tables 2.3-2.6 against hand-computed cases."""

import numpy as np
import pytest

from cbtools.pose import metrics as M
from cbtools.pose.constants import KEYPOINTS


def test_keypoint_order_is_the_shared_one():
    assert KEYPOINTS == ("cabin", "boom_stick", "stick_bucket", "bucket_tip")
    assert M.COMPONENTS == ("boom", "stick", "bucket")


def _truth2d():
    # two frames; bucket (stick_bucket-bucket_tip) 40 px long in frame 0 and 20 px in frame 1
    return np.array([[[0, 0], [100, 0], [100, 60], [100, 100]],
                     [[0, 0], [50, 0], [50, 30], [50, 50]]], dtype=float)


def test_table_2_3_by_hand():
    t = _truth2d()
    e = t.copy()
    e[0, 0] += [3, 4]      # 5 px, within 20 px
    e[0, 3] += [0, 25]     # 25 px > 0.5 * 40
    e[1, 1] += [6, 8]      # 10 px, exactly the threshold 0.5 * 20: correct (<=)
    e[1, 2] = np.nan       # missing estimate: wrong, not in the mean
    depth = np.array([[10.0, 10.0, 10.0, 10.0], [20.0, 20.0, 20.0, 20.0]])
    r = M.table_2_3(e, t, depth, focal_px=500.0)
    assert np.allclose(r.px, [2.5, 5.0, 0.0, 12.5])
    # mm = px * z / f * 1000: 5 px at 10 m, f 500 px -> 100 mm; 10 px at 20 m -> 400 mm
    assert np.allclose(r.mm, [50.0, 200.0, 0.0, 250.0])
    assert r.px_all == pytest.approx((5 + 25 + 10) / 7)
    assert np.allclose(r.pck, [100.0, 100.0, 50.0, 50.0])
    assert r.pck_all == pytest.approx(6 / 8 * 100)
    assert r.n.tolist() == [2, 2, 2, 2]


def test_table_2_3_valid_mask_and_per_frame_focal():
    t = _truth2d()
    e = t + [1.0, 0.0]
    valid = np.array([[True, True, True, False], [True, True, True, True]])
    r = M.table_2_3(e, t, np.ones((2, 4)), focal_px=np.array([1000.0, 500.0]), valid=valid)
    assert r.n.tolist() == [2, 2, 2, 1]
    assert np.allclose(r.mm, [1.5, 1.5, 1.5, 2.0])


def test_pck_threshold_is_half_the_true_bucket():
    assert M.pck_threshold(_truth2d()).tolist() == [20.0, 10.0]
    assert M.pck_threshold(_truth2d(), alpha=0.2).tolist() == [8.0, 4.0]


def test_px_to_mm():
    assert M.px_to_mm(np.array([[2.0]]), np.array([[5.0]]), 1000.0)[0, 0] == pytest.approx(10.0)


def test_table_2_4_length_error_percent():
    t = _truth2d()  # boom 100, stick 60, bucket 40 in frame 0; half in frame 1
    e = t.copy()
    e[0, 1] = [110, 0]     # boom 110 (+10%), stick |(100,60)-(110,0)| = sqrt(100+3600)
    e[1, 3] = [50, 40]     # bucket 10 instead of 20 (-50%)
    r = M.table_2_4(e, t)
    stick0 = abs(np.hypot(10, 60) - 60) / 60 * 100
    assert np.allclose(r, [10 / 2, stick0 / 2, 50 / 2])


def test_table_2_5_cabin_alignment_by_hand():
    t = np.array([[[0, 0, 10], [1, 0, 10], [1, 1, 10], [1, 2, 10]]], dtype=float)
    # the estimate: the truth shifted by 0.5 m (removed by the alignment), boom_stick 3 cm off
    # and the bucket tip 4 cm off
    e = t + [0.5, -0.2, 1.0]
    e[0, 1] += [0.03, 0.0, 0.0]
    e[0, 3] += [0.0, 0.0, 0.04]
    r = M.table_2_5(e, t)
    assert np.isnan(r.mm[0])
    assert np.allclose(r.mm[1:], [30.0, 0.0, 40.0])
    assert r.mm_all == pytest.approx(70.0 / 3)
    assert np.allclose(M.cabin_aligned(e, t)[0, 0], t[0, 0])


def test_table_2_6_bucket_xyz_by_group():
    t = np.zeros((3, 4, 3))
    e = np.zeros((3, 4, 3))
    e[:, 3] = [[0.1, -0.2, 0.3], [0.3, 0.0, -0.1], [0.01, 0.02, 0.03]]
    r = M.table_2_6(e, t, groups=np.array([45, 45, 90]))
    assert set(r) == {45, 90}
    assert np.allclose(r[45], [200.0, 100.0, 200.0])
    assert np.allclose(r[90], [10.0, 20.0, 30.0])
    # the alignment moves the bucket with the cabin
    e[:, 0] = [0.1, 0.0, 0.0]
    assert np.allclose(M.bucket_xyz_error(e, t)[0], [0.0, 200.0, 300.0])
    assert np.allclose(M.bucket_xyz_error(e, t, align_cabin=False)[0], [100.0, 200.0, 300.0])


def test_shapes_refused():
    with pytest.raises(ValueError, match="N, 4"):
        M.table_2_5(np.zeros((2, 3, 3)), np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="groups"):
        M.table_2_6(np.zeros((2, 4, 3)), np.zeros((2, 4, 3)), groups=[1])
