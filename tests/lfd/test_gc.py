"""Generalized cylinder geometry on analytic tubes, and the quaternion mean against scipy."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from cbtools.lfd import quat as Q
from cbtools.lfd.gc.gc import build_gc, insertion_index
from cbtools.lfd.gc.sections import periodic_spline, section_curves

from lfd_synth import arc_demos, tube_demos


def assert_proper_frames(frames):
    eye = np.einsum("nji,njk->nik", frames, frames)
    assert np.allclose(eye, np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(frames), 1.0, atol=1e-9)


def test_straight_tube_area_and_constant_frames():
    r = 0.05
    gc = build_gc(tube_demos(m=8, radius=r))
    assert np.allclose(gc.directrix[:, :2], 0.0, atol=1e-12)
    assert gc.areas == pytest.approx(np.full(gc.n, np.pi * r * r), rel=2e-3)
    assert gc.radii == pytest.approx(np.full_like(gc.radii, r), rel=5e-3)
    assert_proper_frames(gc.frames)
    # A Frenet frame is undefined on a straight line; these must not move at all.
    assert np.allclose(gc.frames, gc.frames[0], atol=1e-12)
    assert np.allclose(gc.frames[:, :, 2], [0, 0, 1])


def test_curved_tube_known_radius_and_no_flips():
    r = 0.04
    demos = arc_demos(m=8, radius=r, big_r=0.8)
    gc = build_gc(demos)
    inner = slice(20, gc.n - 20)  # central differences are one-sided at the very ends
    assert gc.areas[inner] == pytest.approx(np.full(gc.n - 40, np.pi * r * r), rel=5e-3)
    assert_proper_frames(gc.frames)
    t = gc.frames[:, :, 2]
    chord = np.diff(gc.directrix, axis=0)
    assert np.all(np.einsum("ij,ij->i", t[1:-1], chord[1:]) > 0)  # tangents point forward
    # No flips: neighbouring normals stay within the turn of the curve per step.
    dv = np.einsum("ij,ij->i", gc.frames[1:, :, 0], gc.frames[:-1, :, 0])
    assert dv.min() > np.cos(0.05)
    # A planar arc's rotation-minimizing frame keeps the plane's normal as one axis.
    z_comp = np.abs(gc.frames[:, 2, :2])  # z components of v and xi
    assert np.allclose(np.sort(z_comp, axis=1)[:, 1], 1.0, atol=1e-6)


def test_helix_frames_rotation_minimizing():
    u = np.linspace(0, 4 * np.pi, 800)
    centre = np.stack([0.3 * np.cos(u), 0.3 * np.sin(u), 0.05 * u], 1)
    offs = [np.array([0.02 * np.cos(a), 0.02 * np.sin(a), 0.0]) for a in np.linspace(0, 2 * np.pi, 4, endpoint=False)]
    demos = np.stack([np.hstack([centre + o, np.tile([0, 0, 0, 1.0], (len(u), 1))]) for o in offs])
    gc = build_gc(demos)
    assert_proper_frames(gc.frames)
    # Rotation-minimizing: v changes only along the tangent, d v . xi ~ 0 (no twist).
    dv = np.diff(gc.frames[:, :, 0], axis=0)
    twist = np.abs(np.einsum("ij,ij->i", dv, gc.frames[:-1, :, 1]))
    assert twist.max() < 1e-3


def test_periodic_spline_matches_scipy():
    rng = np.random.default_rng(0)
    for k in (2, 3, 4, 9):
        x = np.sort(rng.uniform(-np.pi, np.pi, (6, k)), axis=1)
        y = rng.uniform(0.2, 1.0, (6, k))
        a = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        val, der = periodic_spline(x, y, a)
        for b in range(6):
            cs = CubicSpline(np.r_[x[b], x[b, 0] + 2 * np.pi], np.r_[y[b], y[b, 0]], bc_type="periodic")
            aa = (a - x[b, 0]) % (2 * np.pi) + x[b, 0]
            assert np.allclose(val[b], cs(aa), atol=1e-12)
            assert np.allclose(der[b], cs(aa, 1), atol=1e-10)


def test_ellipse_area_eq316():
    a, b = 0.08, 0.03
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False) + 0.1
    pts = np.stack([a * np.cos(t), b * np.sin(t)], -1)[None]
    radii, areas = section_curves(pts, np.linspace(0, 2 * np.pi, 64, endpoint=False), 256)
    assert areas[0] == pytest.approx(np.pi * a * b, rel=2e-3)
    assert radii[0, 0] == pytest.approx(a, rel=1e-3) and radii[0, 16] == pytest.approx(b, rel=1e-3)


def test_collinear_points_do_not_blow_up():
    # Four demos almost on a line through the mean: a polar spline rho(theta) swings to metres.
    pts = np.array([[[0.02, 0.0], [0.0004, 0.0003], [-0.01, 0.0001], [-0.0104, -0.0004]]])
    radii, areas = section_curves(pts, np.linspace(0, 2 * np.pi, 64, endpoint=False))
    assert radii.max() < 0.03 and areas[0] < 1e-4


def test_insertion_is_narrowing_on_the_way_through_the_plane():
    n = 300
    s = np.linspace(0, 1, n)
    z = np.where(s < 0.7, s / 0.7 * 1.2, 1.2 - (s - 0.7) / 0.3 * 0.2)  # up past z=1, back to 1
    # radius: wide, narrow at z = 1 on the way up (s ~ 0.58), and tiny at the end
    rad = 0.05 - 0.045 * np.exp(-((s - 0.5833) / 0.05) ** 2) - 0.049 * np.clip((s - 0.9) / 0.1, 0, 1)
    demos = []
    for i in range(6):
        a = 2 * np.pi * i / 6
        pos = np.stack([rad * np.cos(a), rad * np.sin(a), z], 1)
        demos.append(np.hstack([pos, np.tile([0, 0, 0, 1.0], (n, 1))]))
    gc = build_gc(np.stack(demos), object_size=(0.4, 0.4, 0.01))
    assert abs(gc.insertion_index - 175) <= 3
    assert gc.areas[-1] < gc.areas[gc.insertion_index]  # the global minimum is the end
    half = 0.5 * np.linalg.norm([0.4, 0.4, 0.01])
    near = np.flatnonzero(np.abs(gc.directrix[:, 2] - gc.directrix[-1, 2]) <= half)
    assert np.array_equal(gc.critical_indices, near)


def test_insertion_without_plane_crossing_trims_tails():
    areas = np.r_[np.linspace(5, 3, 30), np.linspace(3, 1, 20), np.linspace(1, 4, 20),
                  np.linspace(4, 0.1, 30)]
    assert insertion_index(areas) == 49  # the first of the two samples of area 1, not the end


def test_quaternion_mean_matches_scipy():
    rng = np.random.default_rng(3)
    base = Rotation.from_euler("xyz", [0.4, -0.2, 1.0])
    rots = base * Rotation.from_rotvec(rng.normal(0, 0.2, (20, 3)))
    q = rots.as_quat()
    q[::3] *= -1  # signs must not matter
    w = rng.uniform(0.2, 2.0, 20)
    for weights in (None, w):
        want = rots.mean(weights=weights).as_quat()
        got = Q.eigen_mean(q, weights)
        assert np.degrees(Q.angle_between(got, want)) < 1e-6


def test_windowed_mean_half_zero_is_per_index_mean():
    rng = np.random.default_rng(4)
    q = Rotation.from_rotvec(rng.normal(0, 0.3, (5 * 30, 3))).as_quat().reshape(5, 30, 4)
    got = Q.windowed_eigen_mean(q, 0)
    for s in range(30):
        assert np.degrees(Q.angle_between(got[s], Q.eigen_mean(q[:, s]))) < 1e-6


def test_critical_orientation_is_mean_of_demos():
    demos = tube_demos(m=4, n=100)
    rng = np.random.default_rng(5)
    rots = Rotation.from_rotvec(rng.normal(0, 0.05, (4, 3)))
    demos[..., 3:] = np.repeat(rots.as_quat()[:, None], 100, axis=1)
    gc = build_gc(demos, orientation_window=0)
    want = rots.mean().as_quat()
    assert np.degrees(Q.angle_between(gc.critical_orientations, want)).max() < 1e-6


def test_section_point_comes_from_the_window_not_another_pass():
    # Out along x at y = +d, back along x at y = -d: each plane x = c is crossed twice.
    n = 200
    x = np.r_[np.linspace(0, 1, n // 2), np.linspace(1, 0, n // 2)]
    demos = []
    for i, dz in enumerate((0.02, -0.02, 0.0)):
        y = np.where(np.arange(n) < n // 2, 0.1, -0.1) + 0.01 * i
        demos.append(np.hstack([np.stack([x, y, np.full(n, dz)], 1), np.tile([0, 0, 0, 1.0], (n, 1))]))
    gc = build_gc(np.stack(demos), section_window=5)
    out_leg = gc.section_points[:, 20:80]
    assert np.all(out_leg[..., 1] > 0.05)


def test_bad_input():
    with pytest.raises(ValueError, match="at least two demonstrations"):
        build_gc(tube_demos(m=1))
    d = tube_demos(m=3)
    d[1, 5, 0] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite"):
        build_gc(d)


def test_hull_orders_match_scipy_convex_hull():
    from scipy.spatial import ConvexHull

    from cbtools.lfd.gc.sections import hull_orders

    rng = np.random.default_rng(7)
    for m in (3, 4, 6, 12):
        pts = rng.normal(size=(50, m, 2))
        order, size = hull_orders(pts)
        for s in range(50):
            want = list(ConvexHull(pts[s]).vertices)  # counter-clockwise
            got = order[s, :size[s]].tolist()
            k = want.index(got[0])
            assert got == want[k:] + want[:k]
    order, size = hull_orders(np.array([[[0, 0], [1, 0], [2, 0.0]]]))  # collinear: a segment
    assert order[0, :size[0]].tolist() == [0, 2]
