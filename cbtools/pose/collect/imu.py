"""IMU simulation (gyro, accelerometer, fused orientation) and Allan deviation.

Error model, per axis, at sample period dt (the usual continuous-time densities, e.g.
Kalibr's ``imu.yaml``):

* white noise:       n_k ~ N(0, (N / sqrt(dt))^2),       N = *_noise density
* bias random walk:  b_{k+1} = b_k + K sqrt(dt) w_k,     K = *_bias_rw density, b_0 ~ N(0, *_bias_init^2)
* measured = truth + b_k + n_k

Allan deviation of that signal: sigma(tau) = N / sqrt(tau) (white) and K sqrt(tau / 3) (rate
random walk) — what tests/pose/test_pose_imu.py checks.

The orientation output (an Xsens MTw-like attitude filter) is the true orientation with
small white attitude noise, turned about the world z axis by a heading error e_psi that
drifts while the magnetometer is disturbed (the yaw drift near metal of §2.6.2):

    de = s * heading_drift dt + heading_rw sqrt(dt) w        while disturbed (s = +-1 per episode)
    de = -e / heading_recover_tau dt + heading_rw sqrt(dt) w  otherwise

Disturbance episodes are a two-state Markov chain with mean length disturbance_duration and a
long-run disturbed fraction mag_disturbance. Dropouts (no sample at all) start at
dropout_rate per second and last dropout_duration on average (exponential).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from cbtools.pose.checks import in_range, range_text
from cbtools.pose.constants import MAX_DURATION_S, MAX_NOISE, MAX_RATE_HZ

GRAVITY = 9.80665
"""m/s^2, standard gravity; the world z axis points up."""
IMU_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    # field: (low, high, low excluded, high excluded)
    "rate_hz": (0.0, MAX_RATE_HZ, True, False),
    "gyro_noise": (0.0, MAX_NOISE, False, False),
    "gyro_bias_rw": (0.0, MAX_NOISE, False, False),
    "gyro_bias_init": (0.0, MAX_NOISE, False, False),
    "accel_noise": (0.0, MAX_NOISE, False, False),
    "accel_bias_rw": (0.0, MAX_NOISE, False, False),
    "accel_bias_init": (0.0, MAX_NOISE, False, False),
    "attitude_noise": (0.0, MAX_NOISE, False, False),
    "heading_drift": (0.0, MAX_NOISE, False, False),
    "heading_rw": (0.0, MAX_NOISE, False, False),
    "heading_recover_tau": (0.0, MAX_DURATION_S, True, False),
    "mag_disturbance": (0.0, 1.0, False, True),
    "disturbance_duration": (0.0, MAX_DURATION_S, True, False),
    "dropout_rate": (0.0, MAX_RATE_HZ, False, False),
    "dropout_duration": (0.0, MAX_DURATION_S, True, False),
}
"""Allowed range of every ImuParams field (NaN and inf are never allowed)."""


@dataclass(frozen=True)
class ImuParams:
    rate_hz: float = 100.0
    """Output rate of every IMU, Hz."""
    gyro_noise: float = 1.75e-4
    """Gyro white-noise density, rad/s/sqrt(Hz) (Xsens MTw: 0.01 deg/s/sqrt(Hz))."""
    gyro_bias_rw: float = 2.0e-5
    """Gyro bias random-walk density, rad/s^2/sqrt(Hz)."""
    gyro_bias_init: float = 1.0e-3
    """Std of the turn-on gyro bias, rad/s."""
    accel_noise: float = 1.96e-3
    """Accelerometer white-noise density, m/s^2/sqrt(Hz) (Xsens MTw: 200 ug/sqrt(Hz))."""
    accel_bias_rw: float = 2.0e-4
    """Accelerometer bias random-walk density, m/s^3/sqrt(Hz)."""
    accel_bias_init: float = 0.02
    """Std of the turn-on accelerometer bias, m/s^2."""
    attitude_noise: float = 0.0035
    """White noise on the orientation output per axis, rad (0.2 deg)."""
    heading_drift: float = 0.0035
    """Heading drift rate while the magnetometer is disturbed, rad/s (0.2 deg/s)."""
    heading_rw: float = 5.0e-4
    """Heading-error random walk, rad/sqrt(s)."""
    heading_recover_tau: float = 30.0
    """Time constant of the magnetometer pulling the heading error back when undisturbed, s."""
    mag_disturbance: float = 0.3
    """Long-run fraction of time under magnetic disturbance, 0..1 (0 = never)."""
    disturbance_duration: float = 10.0
    """Mean length of one disturbance episode, s."""
    dropout_rate: float = 0.02
    """Dropout onsets per second (0 = never)."""
    dropout_duration: float = 0.5
    """Mean dropout length, s."""

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            lo, hi, lo_open, hi_open = IMU_RANGES[name]
            if not in_range(value, lo, hi, lo_open, hi_open):
                raise ValueError(f"imu {name}={value!r} must be {range_text(lo, hi, lo_open, hi_open)}")


@dataclass(frozen=True)
class ImuSamples:
    """One IMU's output. N samples; ``valid`` False where a dropout ate the sample."""

    t: np.ndarray              # (N,) s
    orientation: np.ndarray    # (N, 4) world_q_body as x, y, z, w (with heading error)
    gyro: np.ndarray           # (N, 3) rad/s in the body frame
    accel: np.ndarray          # (N, 3) m/s^2 specific force in the body frame
    valid: np.ndarray          # (N,) bool
    heading_error: np.ndarray  # (N,) rad, the simulated yaw error (truth for evaluation)
    disturbed: np.ndarray      # (N,) bool, magnetometer disturbed


def rot_log(R: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations -> (N, 3) rotation vectors."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(R).as_rotvec()


def true_motion(t: np.ndarray, world_R_body: np.ndarray, world_p: np.ndarray,
                ) -> tuple[np.ndarray, np.ndarray]:
    """Body angular rate (N, 3) rad/s and specific force (N, 3) m/s^2 from sampled poses.

    Central differences (one-sided at the ends): omega_k = log(R_{k-1}^T R_{k+1}) / (2 dt),
    a_k = (p_{k+1} - 2 p_k + p_{k-1}) / dt^2, f_body = R^T (a + g z).
    """
    n = len(t)
    R = np.asarray(world_R_body, dtype=np.float64)
    p = np.asarray(world_p, dtype=np.float64)
    if n < 3:
        return np.zeros((n, 3)), np.einsum("nji,j->ni", R, np.array([0.0, 0.0, GRAVITY]))
    dt = float(np.median(np.diff(t)))
    lo = np.r_[0, np.arange(n - 2), n - 2]
    hi = np.r_[1, np.arange(2, n), n - 1]
    span = (hi - lo) * dt
    omega = rot_log(np.einsum("nji,njk->nik", R[lo], R[hi])) / span[:, None]
    acc = np.zeros_like(p)
    acc[1:-1] = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt ** 2
    acc[0], acc[-1] = acc[1], acc[-2]
    f_world = acc + np.array([0.0, 0.0, GRAVITY])
    return omega, np.einsum("nji,nj->ni", R, f_world)


def _random_walk(rng, n: int, dt: float, init: float, density: float) -> np.ndarray:
    steps = rng.normal(0.0, density * np.sqrt(dt), (n, 3))
    steps[0] = rng.normal(0.0, init, 3) if init > 0 else 0.0
    return np.cumsum(steps, axis=0)


def _episodes(rng, n: int, dt: float, mean_on: float, fraction: float) -> np.ndarray:
    """Two-state Markov chain: True for ``fraction`` of the time, episodes ``mean_on`` long."""
    out = np.zeros(n, dtype=bool)
    if fraction <= 0:
        return out
    mean_off = mean_on * (1 - fraction) / fraction
    state = rng.random() < fraction
    i = 0
    while i < n:
        length = max(1, int(round(rng.exponential(mean_on if state else mean_off) / dt)))
        out[i:i + length] = state
        i += length
        state = not state
    return out


def simulate_imu(t: np.ndarray, world_R_body: np.ndarray, world_p: np.ndarray,
                 params: ImuParams, rng: np.random.Generator) -> ImuSamples:
    """Simulate one IMU rigidly mounted at world_p (N, 3) with orientation world_R_body (N, 3, 3).

    t must be uniformly spaced at 1 / params.rate_hz.
    """
    from scipy.spatial.transform import Rotation

    t = np.asarray(t, dtype=np.float64)
    n, dt = len(t), 1.0 / params.rate_hz
    omega, force = true_motion(t, world_R_body, world_p)
    gyro = omega + _random_walk(rng, n, dt, params.gyro_bias_init, params.gyro_bias_rw) \
        + rng.normal(0.0, params.gyro_noise / np.sqrt(dt), (n, 3))
    accel = force + _random_walk(rng, n, dt, params.accel_bias_init, params.accel_bias_rw) \
        + rng.normal(0.0, params.accel_noise / np.sqrt(dt), (n, 3))

    disturbed = _episodes(rng, n, dt, params.disturbance_duration, params.mag_disturbance)
    starts = np.flatnonzero(disturbed & ~np.r_[False, disturbed[:-1]])
    sign = np.ones(n)
    for s in starts:  # one drift direction per episode
        sign[s:] = rng.choice([-1.0, 1.0])
    walk = rng.normal(0.0, params.heading_rw * np.sqrt(dt), n)
    heading = np.zeros(n)
    e = 0.0
    decay = np.exp(-dt / params.heading_recover_tau)
    for k in range(n):
        e = e + sign[k] * params.heading_drift * dt if disturbed[k] else e * decay
        e += walk[k]
        heading[k] = e
    noise = Rotation.from_rotvec(rng.normal(0.0, params.attitude_noise, (n, 3)))
    yaw_err = Rotation.from_rotvec(np.column_stack([np.zeros(n), np.zeros(n), heading]))
    orientation = (yaw_err * Rotation.from_matrix(world_R_body) * noise).as_quat()

    valid = ~_episodes(rng, n, dt, params.dropout_duration,
                       params.dropout_rate * params.dropout_duration
                       / (1 + params.dropout_rate * params.dropout_duration))
    return ImuSamples(t, orientation, gyro, accel, valid, heading, disturbed)


def allan_deviation(y: np.ndarray, dt: float, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of a rate signal y (N,) sampled every dt s.

    sigma^2(tau) = sum_k (theta_{k+2m} - 2 theta_{k+m} + theta_k)^2 / (2 tau^2 (N - 2m)),
    theta = cumulative integral of y, tau = m dt. Returns (taus actually used, sigma).
    """
    y = np.asarray(y, dtype=np.float64)
    theta = np.r_[0.0, np.cumsum(y) * dt]
    ms = np.unique(np.clip(np.round(np.asarray(taus) / dt).astype(int), 1, (len(y) - 1) // 2))
    sig = []
    for m in ms:
        d = theta[2 * m:] - 2 * theta[m:-m] + theta[:-2 * m]
        sig.append(np.sqrt(np.sum(d ** 2) / (2 * (m * dt) ** 2 * len(d))))
    return ms * dt, np.array(sig)
