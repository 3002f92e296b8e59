"""IMU simulation: noise statistics match their parameters (Allan deviation), drift, dropouts."""

import numpy as np
import pytest

from cbtools.pose.collect.imu import GRAVITY, ImuParams, allan_deviation, simulate_imu, true_motion


def _still(n, rate):
    t = np.arange(n) / rate
    return t, np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3))


QUIET = dict(gyro_bias_init=0.0, accel_bias_init=0.0, attitude_noise=0.0, heading_drift=0.0,
             heading_rw=0.0, mag_disturbance=0.0, dropout_rate=0.0)


def test_white_noise_allan_matches_density():
    p = ImuParams(rate_hz=100.0, gyro_noise=2e-3, gyro_bias_rw=0.0, accel_noise=5e-3, accel_bias_rw=0.0, **QUIET)
    s = simulate_imu(*_still(200_000, p.rate_hz), p, np.random.default_rng(0))
    for y, density in ((s.gyro, p.gyro_noise), (s.accel - [0, 0, GRAVITY], p.accel_noise)):
        taus, sig = allan_deviation(y[:, 0], 1 / p.rate_hz, np.array([0.1, 1.0, 10.0]))
        # white noise: sigma(tau) = N / sqrt(tau)
        assert np.allclose(sig * np.sqrt(taus), density, rtol=0.1)


def test_bias_random_walk_allan_matches_density():
    p = ImuParams(rate_hz=50.0, gyro_noise=1e-6, gyro_bias_rw=1e-3, accel_noise=1e-6, accel_bias_rw=0.0, **QUIET)
    s = simulate_imu(*_still(200_000, p.rate_hz), p, np.random.default_rng(1))
    taus, sig = allan_deviation(s.gyro[:, 1], 1 / p.rate_hz, np.array([2.0, 10.0, 50.0]))
    # rate random walk: sigma(tau) = K sqrt(tau / 3)
    assert np.allclose(sig / np.sqrt(taus / 3), p.gyro_bias_rw, rtol=0.3)


def test_allan_against_allantools():
    allantools = pytest.importorskip("allantools")
    y = np.random.default_rng(2).normal(0, 1, 20_000)
    taus, ours = allan_deviation(y, 0.01, np.array([0.05, 0.5, 5.0]))
    t2, theirs, *_ = allantools.oadev(y, rate=100.0, data_type="freq", taus=taus)
    assert np.allclose(t2, taus) and np.allclose(ours, theirs, rtol=1e-9)


def test_heading_drifts_only_under_disturbance():
    base = dict(QUIET, heading_drift=0.01, heading_recover_tau=5.0)
    quiet = simulate_imu(*_still(30_000, 100.0), ImuParams(**base), np.random.default_rng(3))
    assert np.abs(quiet.heading_error).max() == 0
    p = ImuParams(**{**base, "mag_disturbance": 0.5, "disturbance_duration": 20.0})
    s = simulate_imu(*_still(30_000, 100.0), p, np.random.default_rng(3))
    assert 0.3 < s.disturbed.mean() < 0.7
    rate = np.abs(np.diff(s.heading_error)) * p.rate_hz
    assert np.allclose(rate[s.disturbed[1:] & s.disturbed[:-1]], p.heading_drift)
    # the reported orientation is the truth turned by the heading error about world z
    from scipy.spatial.transform import Rotation
    yaw = Rotation.from_quat(s.orientation).as_euler("ZYX")[:, 0]
    assert np.allclose(np.angle(np.exp(1j * (yaw - s.heading_error))), 0, atol=1e-9)


def test_dropouts_fraction_and_seed():
    p = ImuParams(dropout_rate=0.5, dropout_duration=0.2)
    args = _still(100_000, p.rate_hz)
    a = simulate_imu(*args, p, np.random.default_rng(4))
    b = simulate_imu(*args, p, np.random.default_rng(4))
    expect = 0.5 * 0.2 / (1 + 0.5 * 0.2)
    assert abs((~a.valid).mean() - expect) < 0.03
    assert np.array_equal(a.gyro, b.gyro) and np.array_equal(a.valid, b.valid)


def test_true_motion_of_a_spinning_accelerating_body():
    from scipy.spatial.transform import Rotation
    t = np.arange(2000) / 100.0
    R = Rotation.from_euler("z", (0.5 * t)[:, None]).as_matrix()
    p = np.column_stack([t ** 2, np.zeros_like(t), np.zeros_like(t)])  # a = 2 m/s^2 along x
    omega, f = true_motion(t, R, p)
    assert np.allclose(omega[5:-5], [0, 0, 0.5], atol=1e-9)
    world_f = np.einsum("nij,nj->ni", R, f)
    assert np.allclose(world_f[5:-5], [2.0, 0, GRAVITY], atol=1e-6)
