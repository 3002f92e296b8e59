"""Algorithm 1 (plane to plane, eta kept), GC / GCO orientations and Algorithm 3's cases."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cbtools.lfd import quat as Q
from cbtools.lfd.align.align import align_demos
from cbtools.lfd.gc.gc import build_gc
from cbtools.lfd.reproduce.reproduce import (
    orientations,
    positions,
    project_step,
    reproduce,
    reproduce_detail,
    sample_section_point,
)

from lfd_synth import arc_demos, insertion_demos


@pytest.fixture(scope="module")
def arc_gc():
    d = arc_demos(m=6, n=300, radius=0.05, big_r=0.6)
    # an elliptical, twisting cross-section: scale the demos' offsets unevenly
    centre = d[..., :3].mean(axis=0)
    d[..., :3] = centre + (d[..., :3] - centre) * np.array([1.0, 1.0, 0.5])
    return build_gc(d)


@pytest.fixture(scope="module")
def ins_gc():
    return build_gc(align_demos(insertion_demos(4), epsilon=0.001, n=300).aligned,
                    object_size=(0.3, 0.3, 0.01))


def test_closed_form_equals_step_by_step(arc_gc):
    rng = np.random.default_rng(0)
    p = sample_section_point(arc_gc, 0, rng, 0.8)
    loc = arc_gc.locate(p)
    closed = positions(arc_gc, 0, loc.eta, loc.theta, converge=False)
    step = [p]
    for t in range(arc_gc.n - 1):
        step.append(project_step(arc_gc, step[-1], t, loc.eta))
    assert np.allclose(closed, np.array(step), atol=1e-9)


def test_eta_kept_and_inside(arc_gc):
    rng = np.random.default_rng(1)
    for _ in range(10):
        p = sample_section_point(arc_gc, 0, rng)
        traj = reproduce(arc_gc, p, method="gc", converge=False)
        eta0 = arc_gc.locate(p).eta
        assert eta0 <= 1.0
        for s in range(0, arc_gc.n, 37):
            loc = arc_gc.local(traj[s, :3], s)
            assert abs(loc[2]) < 1e-9  # in the cross-section's plane
            r = np.hypot(loc[0], loc[1])
            g = arc_gc.radius_at(np.arctan2(loc[1], loc[0]), np.array([s]))[0]
            assert r / g == pytest.approx(eta0, abs=1e-9)  # Eq 3.14 ratio preserved


def test_converge_ends_on_target(ins_gc):
    rng = np.random.default_rng(2)
    p = sample_section_point(ins_gc, 0, rng)
    traj = reproduce(ins_gc, p)
    assert np.allclose(traj[0, :3], p)
    assert np.allclose(traj[-1, :3], ins_gc.directrix[-1], atol=1e-12)


@pytest.mark.parametrize("method", ["gc", "gco1", "gco"])
def test_orientation_constraints(ins_gc, method):
    q = orientations(ins_gc, 0, method)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    ang = lambda a, b: np.degrees(Q.angle_between(a, b))  # noqa: E731
    assert ang(q[-1], ins_gc.mean_orientations[-1]) < 1e-6  # the grid-fitting orientation
    assert ang(q[0], ins_gc.mean_orientations[0]) < 1e-6
    assert ang(q[1:], q[:-1]).max() < 2.0  # smooth: no jump between waypoints
    if method == "gco1":
        i = ins_gc.insertion_index
        assert ang(q[i], ins_gc.critical_orientations[list(ins_gc.critical_indices).index(i)]) < 1e-6
    if method == "gco":
        assert ang(q[ins_gc.critical_indices], ins_gc.critical_orientations).max() < 1e-6
    if method == "gc":  # one slerp from start to end, the insertion tilt is not reached
        tilt = ang(q[ins_gc.insertion_index], ins_gc.mean_orientations[ins_gc.insertion_index])
        assert tilt > 10


def test_critical_zone_has_tilted_insertion(ins_gc):
    i = ins_gc.insertion_index
    assert abs(ins_gc.directrix[i, 2] - 1.0) < 0.05  # the opening at z = 1
    tilt = np.degrees(Rotation.from_quat(ins_gc.critical_orientations).magnitude())
    assert tilt.max() > 30  # tilted through the opening, level at the end


def test_case_inside_starts_at_its_cross_section(ins_gc):
    rng = np.random.default_rng(3)
    p = sample_section_point(ins_gc, 120, rng, 0.5)
    r = reproduce_detail(ins_gc, p)
    assert r.case == "inside" and r.start_index == 120
    assert len(r.trajectory) == ins_gc.n - 120


def test_case_coplanar_connects_on_first_plane(ins_gc):
    f = ins_gc.frames[0]
    p0 = ins_gc.directrix[0] + 0.5 * f[:, 0]  # far outside, in the plane S_0
    r = reproduce_detail(ins_gc, p0)
    assert r.case == "coplanar"
    traj = r.trajectory
    assert np.allclose(traj[0, :3], p0)
    k = len(traj) - ins_gc.n  # the connecting line, then the GC trajectory from S_0
    seg = traj[:k + 1, :3] - p0
    assert np.allclose(np.cross(seg[1:], seg[-1]), 0.0, atol=1e-9)  # a straight line
    assert abs((traj[k, :3] - ins_gc.directrix[0]) @ f[:, 2]) < 1e-9  # lands on S_0
    assert ins_gc.locate(traj[k, :3]).eta == pytest.approx(0.5)


def test_case_vertex_rebuilds_gc_from_start(ins_gc):
    p0 = ins_gc.directrix[0] + np.array([0.3, 0.2, -0.4])
    r = reproduce_detail(ins_gc, p0, target_xyz=[0.6, 0.0, 1.0], rng=np.random.default_rng(4))
    assert r.case == "vertex"
    assert np.allclose(r.trajectory[0, :3], p0)
    assert r.gc.areas[0] == 0.0 and np.allclose(r.gc.directrix[0], p0)  # S_0 is the vertex
    assert r.gc.locate(r.trajectory[1, :3]).index == 1  # p_1 sampled on S_1
    assert np.allclose(r.trajectory[-1, :3], [0.6, 0.0, 1.0], atol=1e-9)  # translated target
    assert r.gc.n > ins_gc.n


def test_target_translation_moves_everything(ins_gc):
    rng = np.random.default_rng(5)
    p = sample_section_point(ins_gc, 0, rng)
    off = np.array([0.6, -0.6, 0.0])
    a = reproduce(ins_gc, p, converge=True)
    b = reproduce(ins_gc, p + off, target_xyz=ins_gc.directrix[-1] + off)
    assert np.allclose(a[:, :3] + off, b[:, :3], atol=1e-9)
    assert np.allclose(a[:, 3:], b[:, 3:])


def test_bad_arguments(ins_gc):
    with pytest.raises(ValueError, match="method must be one of"):
        reproduce(ins_gc, ins_gc.directrix[0], method="gcx")
    with pytest.raises(ValueError, match="not finite"):
        reproduce(ins_gc, [np.nan, 0, 0])


def test_start_just_off_first_plane_keeps_its_ratio(ins_gc):
    rng = np.random.default_rng(6)
    p = sample_section_point(ins_gc, 0, rng, 0.8)
    eta = ins_gc.locate(p).eta
    step = np.linalg.norm(np.diff(ins_gc.directrix, axis=0), axis=1).max()
    off = p - 2 * step * ins_gc.frames[0][:, 2]  # before S_0 (no plane holds it), within the radius
    r = reproduce_detail(ins_gc, off, coplanar_tol=3 * step)
    assert r.case == "coplanar" and r.eta == pytest.approx(eta, rel=1e-6)
    assert np.allclose(r.trajectory[0, :3], off)
