"""EKF fusion of the IMU (sensor-based) and vision keypoints (§2.4.3, Fig 2.9/2.10).

One filter per keypoint (the models below are block-diagonal with identical blocks, so the
keypoints decouple exactly), each run with filterpy's ``ExtendedKalmanFilter`` through
``predict()`` then ``update()``.

State, per keypoint:   x = p (3,), the keypoint's position, m, in the frame of the inputs
                       (the camera optical frame for the stages), covariance P (3, 3), m^2.

Predict (Fig 2.10: X' = f(X, u_k), P' = F P F^T + Q), one of, per frame t:

* IMU at t (the seed's case): the motion is the IMU keypoint's displacement since the last
  frame s < t that had an IMU keypoint, applied to the filter's estimate at s::

      x' = x_s + u,  u = imu_t - imu_s          F = I (3, 3), B = I
      P' = P_s + Q (t - s),  Q = q^2 dt I        q: m / sqrt(s), dt: s per frame

  With s = t - 1 this is x' = x_{t-1} + (imu_t - imu_{t-1}). The IMU's slow drift cancels in
  the difference; where the IMU was missing in between, the state from before the gap carries
  the drift estimate (x_s - imu_s) across it. A first IMU sample, with no s, gives x' = imu_t,
  P' = p0 I.
* no IMU at t, vision at t ("the vision data will be used for the prediction step"): the
  prediction is the vision keypoint, x' = z_t, P' = R (F = 0, B = I, u = z_t, Q = R), and no
  update follows (z_t would be counted twice). The output is then the vision pose.
* neither: x' = x, P' = P + Q (F = I, u = 0; nothing seen, the uncertainty grows).

Update, only where vision at t is present and was not the prediction (Fig 2.10)::

      y = z - h(x'),  h(x) = x,  H = dh/dx = I (3, 3)
      S = H P' H^T + R,  R = r^2 I               r: m, the vision keypoint's error
      K = P' H^T S^-1,  x = x' + K y,  P = (I - K H) P'
      (filterpy's Joseph form (I-KH) P (I-KH)^T + K R K^T, equal for this optimal K)

Missing data are NaN (any NaN coordinate makes that keypoint missing at that frame). A
keypoint with neither input so far stays NaN. The models are linear, so this EKF is the
Kalman filter; the EKF form is the seed's (and leaves room for a nonlinear h, e.g. pixels).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

I3 = np.eye(3)


def _h_jacobian(x: np.ndarray) -> np.ndarray:
    return I3


def _hx(x: np.ndarray) -> np.ndarray:
    return x


def fuse_ekf(imu_kp: np.ndarray, vision_kp: np.ndarray, dt: float, q: float, r: float,
             p0: float | None = None) -> np.ndarray:
    """EKF-fused keypoints.

    imu_kp, vision_kp : (T, K, 3) m, NaN where missing; frames 1 / dt apart.
    dt : s between frames (> 0).   q : m / sqrt(s), IMU displacement noise (>= 0).
    r  : m, vision noise std (> 0).   p0 : m^2, variance of a first IMU sample (default r^2).
    Returns (T, K, 3) m, NaN where the keypoint has not been seen by either source yet.
    """
    imu = np.asarray(imu_kp, dtype=np.float64)
    vis = np.asarray(vision_kp, dtype=np.float64)
    if imu.shape != vis.shape or imu.ndim != 3 or imu.shape[2] != 3:
        raise ValueError(f"imu_kp and vision_kp must both be (T, K, 3), got {imu.shape} and {vis.shape}")
    if not (dt > 0 and q >= 0 and r > 0) or (p0 is not None and not p0 > 0):
        raise ValueError(f"need dt > 0, q >= 0, r > 0, p0 > 0; got {dt}, {q}, {r}, {p0}")
    p0 = r * r if p0 is None else p0
    out = np.full_like(imu, np.nan)
    for k in range(imu.shape[1]):
        out[:, k] = _fuse_one(imu[:, k], vis[:, k], q * q * dt, r * r, p0)
    return out


def _fuse_one(imu: np.ndarray, vis: np.ndarray, q_var: float, r_var: float, p0: float) -> np.ndarray:
    """One keypoint: imu, vis (T, 3) m with NaN rows -> (T, 3) m."""
    f = ExtendedKalmanFilter(dim_x=3, dim_z=3, dim_u=3)
    f.R = r_var * I3
    has_imu = np.isfinite(imu).all(axis=1)
    has_vis = np.isfinite(vis).all(axis=1)
    out = np.full((len(imu), 3), np.nan)
    started = False
    anchor = None  # (s, x_s, P_s, imu_s): the last frame with an IMU keypoint
    for t in range(len(imu)):
        vision_predicts = False
        if has_imu[t]:
            if anchor is None:
                f.x, f.P = np.zeros((3, 1)), np.zeros((3, 3))
                f.F, f.B, f.Q = I3, I3, p0 * I3
                u = imu[t][:, None]
            else:
                s, x_s, p_s, imu_s = anchor
                f.x, f.P = x_s.copy(), p_s.copy()
                f.F, f.B, f.Q = I3, I3, q_var * (t - s) * I3
                u = (imu[t] - imu_s)[:, None]
            f.predict(u=u)
        elif has_vis[t]:
            f.F, f.B, f.Q = np.zeros((3, 3)), I3, r_var * I3
            f.predict(u=vis[t][:, None])
            vision_predicts = True
        elif started:
            f.F, f.B, f.Q = I3, I3, q_var * I3
            f.predict(u=np.zeros((3, 1)))
        else:
            continue
        started = True
        if has_vis[t] and not vision_predicts:
            f.update(vis[t][:, None], _h_jacobian, _hx)
        if has_imu[t]:
            anchor = (t, f.x.copy(), f.P.copy(), imu[t].copy())
        out[t] = f.x[:, 0]
    return out
