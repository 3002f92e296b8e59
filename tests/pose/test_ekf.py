"""EKF fusion (Fig 2.9/2.10): a hand-computed two-step case, the missing-IMU and
missing-vision paths, and fusion beating either source on a drifting IMU."""

import numpy as np
import pytest

from cbtools.pose.fusion.ekf import fuse_ekf

NAN3 = [np.nan] * 3


def _seq(*rows):
    return np.array(rows, dtype=np.float64)[:, None, :]  # (T, K=1, 3)


# dt = 1 s, q = 0.1 m/sqrt(s) -> Q = 0.01 I; r = 0.2 m -> R = 0.04 I; p0 = r^2 = 0.04
IMU = _seq([1.0, 2.0, 3.0], [1.5, 2.0, 3.0])
VIS = _seq([1.2, 2.0, 2.8], [1.7, 1.93, 3.1])


def test_two_steps_by_hand():
    out = fuse_ekf(IMU, VIS, dt=1.0, q=0.1, r=0.2)
    # t=0: x' = imu_0, P' = 0.04; K = 0.04 / 0.08 = 1/2; x = x' + (z - x') / 2; P = 0.02
    assert np.allclose(out[0, 0], [1.1, 2.0, 2.9])
    # t=1: x' = x_0 + (imu_1 - imu_0) = (1.6, 2.0, 2.9); P' = 0.02 + 0.01 = 0.03
    #      K = 0.03 / 0.07 = 3/7; y = z - x' = (0.1, -0.07, 0.2)
    assert np.allclose(out[1, 0], [1.6 + 0.3 / 7, 2.0 - 0.03, 2.9 + 0.6 / 7], atol=1e-12)


def test_missing_imu_vision_drives_then_imu_resumes_from_its_last_frame():
    imu = np.concatenate([IMU, _seq(NAN3, [2.5, 2.0, 3.0], NAN3)])
    vis = np.concatenate([VIS, _seq([2.0, 2.0, 3.0], NAN3, NAN3)])
    out = fuse_ekf(imu, vis, dt=1.0, q=0.1, r=0.2)
    x1 = np.array([1.6 + 0.3 / 7, 1.97, 2.9 + 0.6 / 7])
    assert np.allclose(out[1, 0], x1)
    # t=2, no IMU: the vision keypoint is the prediction, and nothing updates it again
    assert np.array_equal(out[2, 0], [2.0, 2.0, 3.0])
    # t=3, IMU back, no vision: predict only, from t=1 (the last IMU frame) by imu_3 - imu_1
    assert np.allclose(out[3, 0], x1 + [1.0, 0.0, 0.0])
    # t=4, nothing: the estimate holds
    assert np.array_equal(out[4, 0], out[3, 0])


def test_missing_vision_follows_imu_motion():
    imu = _seq([0.0, 0.0, 5.0], [0.1, 0.0, 5.0], [0.3, 0.1, 5.0])
    vis = _seq([0.2, 0.0, 5.0], NAN3, NAN3)
    out = fuse_ekf(imu, vis, dt=0.1, q=0.05, r=0.1)
    assert np.allclose(out[0, 0], [0.1, 0.0, 5.0])
    assert np.allclose(out[1:, 0] - out[0, 0], imu[1:, 0] - imu[0, 0])


def test_update_shrinks_toward_vision_with_prior_variance():
    # after a gap of n frames of IMU-only prediction the prior is P + n Q, so vision weighs more
    n = 5
    imu = _seq(*([[0.0, 0.0, 0.0]] * (n + 2)))
    vis = _seq([0.0, 0.0, 0.0], *([NAN3] * n), [1.0, 0.0, 0.0])
    out = fuse_ekf(imu, vis, dt=1.0, q=0.1, r=0.2)
    p = 0.02 + n * 0.01 + 0.01  # P after t=0, then n + 1 predictions
    assert out[-1, 0, 0] == pytest.approx(p / (p + 0.04))


def test_nothing_seen_yet_is_nan_and_keypoints_are_independent():
    imu = np.full((3, 2, 3), np.nan)
    vis = np.full((3, 2, 3), np.nan)
    vis[1:, 1] = [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]
    out = fuse_ekf(imu, vis, dt=1.0, q=0.1, r=0.2)
    assert np.isnan(out[:, 0]).all() and np.isnan(out[0, 1]).all()
    assert np.array_equal(out[1:, 1], vis[1:, 1])


def test_fusion_corrects_drift_and_smooths_vision():
    rng = np.random.default_rng(0)
    t = np.arange(400) * 0.05
    truth = np.stack([np.sin(t), np.cos(0.7 * t), 10.0 + 0.3 * np.sin(0.3 * t)], axis=1)[:, None]
    drift = np.stack([0.02 * t, -0.015 * t, 0.01 * t], axis=1)[:, None]  # heading drift, m
    imu = truth + drift + rng.normal(0, 0.002, truth.shape)
    vis = truth + rng.normal(0, 0.05, truth.shape)
    vis[100:140] = np.nan  # an occlusion
    imu[250:280] = np.nan  # an IMU dropout
    out = fuse_ekf(imu, vis, dt=0.05, q=0.02, r=0.05)

    def rms(x):
        return np.sqrt(np.nanmean(np.sum((x - truth) ** 2, axis=-1)))

    assert rms(out) < 0.6 * rms(vis) and rms(out) < 0.3 * rms(imu)
    assert np.isfinite(out).all()


@pytest.mark.parametrize("kw", [{"dt": 0.0}, {"q": -1.0}, {"r": 0.0}, {"p0": 0.0}])
def test_bad_parameters(kw):
    args = {"dt": 1.0, "q": 0.1, "r": 0.2} | kw
    with pytest.raises(ValueError):
        fuse_ekf(IMU, VIS, **args)
    with pytest.raises(ValueError, match="T, K, 3"):
        fuse_ekf(IMU[:, :, :2], VIS[:, :, :2], dt=1.0, q=0.1, r=0.2)
