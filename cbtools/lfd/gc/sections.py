"""Cross-sections of a generalized cylinder: where the demos cross each normal plane, the
closed periodic cubic spline through those points, its area (Eq 3.16) and its radius from
the directrix along sampled angles.

API
---
section_points(demos, curve, tangents, half) -> (M, n, 3)   crossings, searched near each index
section_curves(local_xy, angles, samples, hull) -> (radii (n, A), areas (n,))
hull_orders(points) -> (order, size)  batched CCW convex hulls
periodic_spline(x, y, a) -> (value, derivative)             batched, = scipy CubicSpline periodic
star_radii(curve, angles) / ray_radii(curve, angles) -> (n, A)
"""

from __future__ import annotations

import numpy as np


def section_points(demos: np.ndarray, curve: np.ndarray, tan: np.ndarray, half: int) -> np.ndarray:
    """Where each demo crosses each cross-section plane, (M, n, 3), searched near its own index.

    Looking only within +-half samples of s keeps a looping demo from contributing a point of
    another pass through the same plane. Without a crossing in the window, the window sample
    nearest the plane is projected onto it.
    """
    m, n, _ = demos.shape
    offs = np.arange(-half, half + 1)
    idx = np.clip(np.arange(n)[:, None] + offs[None, :], 0, n - 1)  # (n, W)
    pts = demos[:, idx, :]  # (M, n, W, 3)
    d = np.einsum("mswk,sk->msw", pts - curve[None, :, None, :], tan)
    if len(offs) > 1:
        d0, d1 = d[..., :-1], d[..., 1:]
        cross = (d0 <= 0) & (d1 > 0) | (d0 >= 0) & (d1 < 0)
        denom = np.where(cross, d0 - d1, 1.0)
        lam = np.where(cross, d0 / denom, 0.0)
        score = np.where(cross, np.abs(offs[None, None, :-1] + lam), np.inf)
        k = np.argmin(score, axis=2)  # (M, n)
        has = np.isfinite(np.take_along_axis(score, k[..., None], 2)[..., 0])
        lk = np.take_along_axis(lam, k[..., None], 2)
        a = np.take_along_axis(pts, k[..., None, None], 2)[:, :, 0]
        b = np.take_along_axis(pts, (k + 1)[..., None, None], 2)[:, :, 0]
        hit = a + lk * (b - a)
    else:
        has = np.zeros((m, n), bool)
        hit = pts[:, :, 0]
    near = np.argmin(np.abs(d), axis=2)
    fallback = np.take_along_axis(pts, near[..., None, None], 2)[:, :, 0]
    p = np.where(has[..., None], hit, fallback)
    # Exactly into the plane: remove what is left along the tangent.
    p = p - np.einsum("msk,sk->ms", p - curve[None], tan)[..., None] * tan[None]
    return p


def periodic_spline(x: np.ndarray, y: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched periodic cubic spline, the same curve as ``CubicSpline(..., bc_type='periodic')``.

    x : (B, K) strictly increasing knots spanning less than 2 pi (the period); y : (B, K).
    Returns the value and first derivative at angles a (A,), each (B, A). One dense K x K
    solve per cross-section, batched: scipy's constructor costs ~0.6 ms each, 1 s per GC.
    """
    b, k = x.shape
    if k == 1:
        return np.repeat(y, len(a), axis=1), np.zeros((b, len(a)))
    xe = np.concatenate([x, x[:, :1] + 2 * np.pi], axis=1)  # (B, K+1)
    ye = np.concatenate([y, y[:, :1]], axis=1)
    h = np.diff(xe, axis=1)  # (B, K), h[i] = x[i+1] - x[i] (cyclic)
    slope = np.diff(ye, axis=1) / h
    # Second derivatives m_i: h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1}
    #                         = 6 (slope_i - slope_{i-1}), indices cyclic.
    i = np.arange(k)
    hp = np.roll(h, 1, axis=1)
    a_mat = np.zeros((b, k, k))
    a_mat[:, i, i] += 2 * (hp + h)
    np.add.at(a_mat, (slice(None), i, (i - 1) % k), hp)
    np.add.at(a_mat, (slice(None), i, (i + 1) % k), h)
    rhs = 6 * (slope - np.roll(slope, 1, axis=1))
    m = np.linalg.solve(a_mat, rhs[..., None])[..., 0]
    me = np.concatenate([m, m[:, :1]], axis=1)
    t = (a[None, :] - x[:, :1]) % (2 * np.pi) + x[:, :1]  # (B, A) into [x0, x0 + 2 pi)
    seg = np.clip(np.sum(t[:, :, None] >= xe[:, None, 1:], axis=2), 0, k - 1)
    g = lambda arr: np.take_along_axis(arr, seg, axis=1)  # noqa: E731
    x0, x1, y0, y1, m0, m1, hh = g(xe[:, :-1]), g(xe[:, 1:]), g(ye[:, :-1]), g(ye[:, 1:]), \
        g(me[:, :-1]), g(me[:, 1:]), g(h)
    u, v = x1 - t, t - x0
    val = (m0 * u ** 3 + m1 * v ** 3) / (6 * hh) + (y0 / hh - m0 * hh / 6) * u \
        + (y1 / hh - m1 * hh / 6) * v
    der = (-m0 * u ** 2 + m1 * v ** 2) / (2 * hh) - (y0 / hh - m0 * hh / 6) + (y1 / hh - m1 * hh / 6)
    return val, der


def hull_orders(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex hulls of many small 2D point sets at once, (n, M, 2) -> (order (n, M), size (n,)).

    order[s, :size[s]] are the indices of section s's hull vertices, counter-clockwise from
    the lowest-leftmost point; points inside or on an edge are left out. An edge i -> j is
    one with every point on its left; of several (collinear points), the farthest j.
    """
    n, m, _ = p.shape
    d = p[:, None, :, :] - p[:, :, None, :]  # d[s, i, j] = p_j - p_i
    cross = d[:, :, :, None, 0] * d[:, :, None, :, 1] - d[:, :, :, None, 1] * d[:, :, None, :, 0]
    length = np.linalg.norm(d, axis=3)  # (n, M, M)
    scale = length.max(axis=(1, 2))
    tol = 1e-12 * (scale * scale + 1e-30)
    edge = np.all(cross >= -tol[:, None, None, None], axis=3) & (length > 1e-9 * scale[:, None, None])
    cand = np.where(edge, length, -1.0)
    nxt = np.argmax(cand, axis=2)  # (n, M)
    start = np.lexsort((p[..., 1], p[..., 0]), axis=1)[:, 0] if m > 1 else np.zeros(n, int)
    order = np.full((n, m), -1)
    size = np.zeros(n, int)
    cur = start.copy()
    alive = cand.max(axis=2)[np.arange(n), start] > 0
    order[:, 0] = start
    size[:] = 1
    rows = np.arange(n)
    for k in range(1, m):
        cur = nxt[rows, cur]
        alive &= cur != start
        order[alive, k] = cur[alive]
        size += alive
    return order, size


def hull_order(p: np.ndarray) -> list[int]:
    """Counter-clockwise hull vertex indices of one 2D point set (M, 2)."""
    order, size = hull_orders(np.asarray(p, float)[None])
    return order[0, :size[0]].tolist()


def section_curves(local_xy: np.ndarray, angles: np.ndarray, samples: int = 64,
                   hull: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Closed periodic cubic splines through each cross-section's points; their radii and areas.

    local_xy : (n, M, 2) demo points in the (v, xi) plane of each cross-section, Gamma at 0.
    The points, ordered by angle, are joined by x(u), y(u), periodic cubic splines in the
    cumulative chord length u (the same spline as scipy's ``CubicSpline(bc_type='periodic')``).
    A spline in u stays near the polygon of the points; a polar spline rho(theta) can swing to
    metres when two demos sit at nearly one angle. With ``hull`` (default) a demo inside the
    others' convex hull is enclosed, not threaded: threading it puts a notch into the boundary
    that flips sides, and the trajectory with it, when that demo passes near Gamma.
    Returns radii (n, A), the distance from Gamma to the curve along each of ``angles``
    (outermost crossing; 0 where the ray misses, e.g. at a GC vertex), and areas (n,) by Eq 3.16.
    """
    n, m, _ = local_xy.shape
    if hull:
        orders, sizes = hull_orders(local_xy)
    else:
        orders = np.argsort(np.arctan2(local_xy[..., 1], local_xy[..., 0]), axis=1)
        sizes = np.full(n, m)
    radii = np.zeros((n, len(angles)))
    areas = np.zeros(n)
    for k in np.unique(sizes):
        rows = np.flatnonzero(sizes == k)
        if k < 2:
            continue  # every demo at one point: a GC vertex, radius 0
        idx = orders[rows, :k]
        pts = np.take_along_axis(local_xy[rows], idx[..., None], 1)
        radii[rows], areas[rows] = _closed_splines(pts, angles, samples)
    return radii, areas


def _closed_splines(pts: np.ndarray, angles: np.ndarray, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Radii (R, A) and Eq 3.16 areas (R,) of closed chord-length splines through pts (R, K, 2)."""
    r = len(pts)
    chord = np.linalg.norm(np.roll(pts, -1, axis=1) - pts, axis=2)  # (R, K), to the next point
    scale = chord.max(axis=1, keepdims=True)
    vertex = scale[:, 0] < 1e-12
    chord = np.maximum(chord, 1e-6 * scale + 1e-15)  # coincident demos still get distinct knots
    perim = chord.sum(axis=1, keepdims=True)
    knots = np.concatenate([np.zeros((r, 1)), np.cumsum(chord, axis=1)[:, :-1]], 1)
    knots = knots * (2 * np.pi / perim)  # period 2 pi for periodic_spline
    u = np.arange(samples) * (2 * np.pi / samples)
    x, dx = periodic_spline(knots, pts[..., 0], u)
    y, dy = periodic_spline(knots, pts[..., 1], u)
    # Eq 3.16 by the periodic trapezoid rule in u; the printed equation omits Green's 1/2.
    areas = np.abs(0.5 * np.sum(x * dy - y * dx, axis=1) * (2 * np.pi / samples))
    radii = star_radii(np.stack([x, y], -1), angles)
    areas[vertex] = 0.0
    radii[vertex] = 0.0
    return radii, areas


def star_radii(curve: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """``ray_radii`` for curves that wind once around the origin with rising angle (the usual
    case: the points were ordered by angle), by one sorted search instead of testing every
    segment against every ray; other curves go through ``ray_radii``."""
    n, s_, _ = curve.shape
    phi = np.arctan2(curve[..., 1], curve[..., 0])
    dphi = (np.diff(phi, axis=1, append=phi[:, :1]) + np.pi) % (2 * np.pi) - np.pi
    star = np.all(dphi > 0, axis=1) & (np.abs(dphi.sum(axis=1) - 2 * np.pi) < 1e-6)
    out = np.zeros((n, len(angles)))
    rows = np.flatnonzero(star)
    if len(rows):
        ph = phi[rows, :1] + np.concatenate([np.zeros((len(rows), 1)),
                                             np.cumsum(dphi[rows], axis=1)], axis=1)  # (R, S+1)
        off = 4 * np.pi * np.arange(len(rows))[:, None]
        q = (angles[None, :] - ph[:, :1]) % (2 * np.pi) + ph[:, :1]  # (R, A) in [ph0, ph0 + 2 pi)
        pos = np.searchsorted((ph + off).ravel(), (q + off).ravel(), side="right")
        seg = np.clip(pos.reshape(q.shape) - 1 - (s_ + 1) * np.arange(len(rows))[:, None], 0, s_ - 1)
        c = curve[rows]
        p0 = np.take_along_axis(c, seg[..., None], 1)
        p1 = np.take_along_axis(c, ((seg + 1) % s_)[..., None], 1)
        e = p1 - p0
        d = np.stack([np.cos(angles), np.sin(angles)], -1)[None]
        den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
        t = (p0[..., 0] * e[..., 1] - p0[..., 1] * e[..., 0]) / np.where(np.abs(den) > 1e-18, den, 1.0)
        out[rows] = np.where(np.abs(den) > 1e-18, np.maximum(t, 0.0), 0.0)
    other = np.flatnonzero(~star)
    if len(other):
        out[other] = ray_radii(curve[other], angles)
    return out


def ray_radii(curve: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Distance from the origin along each angle to a closed polyline, (n, A); 0 if missed.

    curve : (n, S, 2). Where a ray crosses the curve more than once the outermost crossing
    counts, so the cross-section is the region the ray sweeps from Gamma to the boundary.
    """
    p = curve[:, None, :, :]  # (n, 1, S, 2)
    e = np.roll(curve, -1, axis=1)[:, None] - p  # segment vectors
    d = np.stack([np.cos(angles), np.sin(angles)], -1)[None, :, None, :]  # (1, A, 1, 2)
    cross = lambda a, b: a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]  # noqa: E731
    den = cross(d, e)  # ray d meets p + s e at t d:  t = cross(p, e) / den, s = cross(p, d) / den
    ok_den = np.abs(den) > 1e-18
    den = np.where(ok_den, den, 1.0)
    t = cross(p, e) / den
    s = cross(p, d) / den
    hit = ok_den & (s >= 0) & (s <= 1) & (t > 0)
    return np.where(hit, t, 0.0).max(axis=2)
