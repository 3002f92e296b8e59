"""Quaternion helpers for the LfD core (scalar-last ``xyzw``, the ROS / scipy order).

API
---
normalize(q)                       -> (..., 4) unit quaternions
sign_continuous(q)                 -> (N, 4) with q[k] . q[k-1] >= 0 (q and -q are one rotation)
sign_align(q, ref)                 -> (..., 4) flipped into the hemisphere of ``ref``
slerp(q0, q1, u)                   -> (..., 4) spherical interpolation, shortest arc
interp_index(q, idx)               -> (K, 4) slerp of a sequence at fractional indices
eigen_mean(q, weights=None)        -> (4,)  Eq 3.17-3.19, max eigenvector of M = sum w q q^T
windowed_eigen_mean(q, half)       -> (n, 4) Eq 3.19 over a window of indices (stacked demos)
angle_between(q0, q1)              -> (...) rotation angle in radians
"""

from __future__ import annotations

import numpy as np


def normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def sign_continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs along a sequence (N, 4) so that consecutive dot products are >= 0."""
    q = np.array(q, dtype=float)
    if len(q) < 2:
        return q
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    # A flip at step k flips every later sample: the parity of flips so far decides the sign.
    flips = np.concatenate([[0], np.cumsum(dots < 0)]) % 2
    q[flips == 1] *= -1.0
    return q


def sign_align(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Flip each quaternion of ``q`` (..., 4) into the hemisphere of ``ref`` (4,) or (..., 4)."""
    q = np.array(q, dtype=float)
    s = np.sign(np.sum(q * ref, axis=-1, keepdims=True))
    s[s == 0] = 1.0
    return q * s


def slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """Shortest-arc spherical linear interpolation, broadcasting over leading axes."""
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    u = np.asarray(u, dtype=float)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.clip(np.abs(d), -1.0, 1.0)
    theta = np.arccos(d)
    s = np.sin(theta)
    small = s < 1e-9
    safe = np.where(small, 1.0, s)
    w0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    w1 = np.where(small, u, np.sin(u * theta) / safe)
    return normalize(w0 * q0 + w1 * q1)


def interp_index(q: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Orientation of a sample sequence ``q`` (N, 4) at fractional indices ``idx`` (K,)."""
    idx = np.clip(np.asarray(idx, dtype=float), 0.0, len(q) - 1)
    i0 = np.minimum(np.floor(idx).astype(int), len(q) - 2) if len(q) > 1 else np.zeros(len(idx), int)
    if len(q) == 1:
        return np.repeat(q, len(idx), axis=0)
    return slerp(q[i0], q[i0 + 1], idx - i0)


def eigen_mean(q: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Average rotation of quaternions ``q`` (K, 4), Eq 3.17-3.19.

    Eq 3.19: M = sum_i w_i q_i q_i^T; Eq 3.18: q_bar = argmax q^T M q, the eigenvector of the
    largest eigenvalue. Invariant to the sign of each q_i, so no sign alignment is needed.
    """
    q = np.asarray(q, dtype=float)
    w = np.ones(len(q)) if weights is None else np.asarray(weights, dtype=float)
    m = np.einsum("k,ki,kj->ij", w, q, q)
    _, vecs = np.linalg.eigh(m)
    out = vecs[:, -1]
    return out if out[3] >= 0 else -out


def windowed_eigen_mean(q: np.ndarray, half: int) -> np.ndarray:
    """Eq 3.19 averaged over demos and a window of indices.

    q : (M, n, 4) orientations of M aligned demos. Returns (n, 4): at index s the eigenvector
    average of every demo's quaternion with index in [s - half, s + half]. The window turns a
    few degrees of recording noise into a smooth orientation profile.
    """
    q = np.asarray(q, dtype=float)
    outer = np.einsum("msi,msj->sij", q, q)  # (n, 4, 4), summed over demos
    n = outer.shape[0]
    c = np.concatenate([np.zeros((1, 4, 4)), np.cumsum(outer, axis=0)])
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    m = c[hi] - c[lo]
    _, vecs = np.linalg.eigh(m)
    out = vecs[:, :, -1]
    # Make the sequence continuous, anchored so the first sample has w >= 0.
    out = sign_continuous(out)
    return out if out[0, 3] >= 0 else -out


def angle_between(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between unit quaternions, broadcasting.

    2 atan2(|q0 - q1|, |q0 + q1|) after sign alignment: exact near 0, where arccos of the
    dot product loses half the digits.
    """
    q0, q1 = np.broadcast_arrays(np.asarray(q0, float), np.asarray(q1, float))
    s = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return 2.0 * np.arctan2(np.linalg.norm(q0 - s * q1, axis=-1), np.linalg.norm(q0 + s * q1, axis=-1))
