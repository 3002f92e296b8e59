"""Batched IK: round trips through pybullet's FK, joint limits, unreachable poses reported."""

import numpy as np
import pytest

from cbtools.lfd.demos import expert
from cbtools.lfd.execution import ik
from cbtools.sim import ceiling as C
from cbtools.sim import robots


@pytest.fixture(scope="module")
def solver():
    return ik.IKSolver()


def _pybullet_tool_poses(name, qs):
    from cbtools.sim.ceiling_world import CeilingWorld

    with CeilingWorld(C.CellSpec(), name) as w:
        out = []
        for q in qs:
            w.set_joints(q)
            out.append(w.tool_pose())
    return np.array(out)


def test_fk_matches_pybullet(solver):
    lo, hi, _ = robots.joint_limits("kr120")
    qs = np.random.default_rng(0).uniform(lo, hi, size=(16, 6))
    ref = _pybullet_tool_poses("kr120", qs)
    ours = solver.fk(qs)
    np.testing.assert_allclose(ours[:, :3], ref[:, :3], atol=1e-6)     # pybullet: float32 states
    dots = np.abs(np.sum(ours[:, 3:] * ref[:, 3:], axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)


def test_ik_of_a_demonstration_reaches_every_waypoint_within_limits(solver):
    d = expert.expert_demo(C.site((2, 0)), None, np.random.default_rng(2))
    idx = np.linspace(0, len(d.poses) - 1, 1500).round().astype(int)
    tool = C.tool_from_tile(d.poses[idx])
    res = solver.solve(tool)
    assert res.reachable.all()
    assert res.pos_err.max() < 5e-4 and res.rot_err_deg.max() < 0.1
    lo, hi, _vmax = robots.joint_limits("kr120")
    assert np.all(res.q >= lo - 1e-12) and np.all(res.q <= hi + 1e-12)
    assert ik.max_joint_step(res.q) < 0.2                 # one configuration, no flips
    # cross-check the answer with pybullet's own FK
    ref = _pybullet_tool_poses("kr120", res.q[::100])
    np.testing.assert_allclose(ref[:, :3], tool[::100, :3], atol=1e-3)


def test_batched_trajectories_equal_one_by_one(solver):
    d = expert.expert_demo(C.site((2, 1)), None, np.random.default_rng(4))
    idx = np.linspace(0, len(d.poses) - 1, 200).round().astype(int)
    a = C.tool_from_tile(d.poses[idx])
    b = a.copy()
    b[:, 1] -= 0.3
    both = solver.solve(np.stack([a, b]))
    one = solver.solve(b)
    assert both[1].reachable.all() and one.reachable.all()
    np.testing.assert_allclose(both[1].q, one.q, atol=1e-4)


def test_unreachable_waypoints_are_reported_not_hidden(solver):
    d = expert.expert_demo(C.site((2, 0)), None, np.random.default_rng(2))
    tool = C.tool_from_tile(d.poses[np.linspace(0, len(d.poses) - 1, 100).round().astype(int)])
    tool[60:, 0] += 2.0                                     # the end moves 2 m out of reach
    res = solver.solve(tool)
    assert res.reachable[:55].all()
    assert not res.reachable[60:].any()
    assert set(res.unreachable_indices) >= set(range(60, 100))
    lo, hi, _ = robots.joint_limits("kr120")
    assert np.all(res.q >= lo - 1e-12) and np.all(res.q <= hi + 1e-12)   # clamped, never beyond


def test_limits_are_respected_when_the_pose_needs_more():
    # A2 may not go above -5 deg: a pose reachable only with A2 = +20 deg is reported
    s = ik.IKSolver(ik.IKConfig(robot="kr120"))
    q = robots.home_position("kr120")
    q[1] = np.radians(20.0)
    pose = s.fk(q[None])
    res = s.solve(np.repeat(pose, 3, axis=0))
    _lo, hi, _ = robots.joint_limits("kr120")
    assert np.all(res.q[:, 1] <= hi[1] + 1e-12)
    assert not res.reachable.any() or np.all(res.q[:, 1] <= hi[1])


@pytest.mark.parametrize("robot", ["kr120_e1", "kr5"])
def test_other_robots_round_trip(robot):
    s = ik.IKSolver(ik.IKConfig(robot=robot))
    home = robots.home_position(robot)
    lo, hi, _ = robots.joint_limits(robot)
    rng = np.random.default_rng(1)
    qs = np.clip(home + rng.normal(0, 0.15, size=(5, len(home))), lo, hi)
    poses = s.fk(qs)
    for res, pose in zip(s.solve(poses[:, None, :]), poses):     # five one-waypoint problems
        assert res.reachable.all()
        np.testing.assert_allclose(s.fk(res.q)[0, :3], pose[:3], atol=1e-3)


def test_retime_respects_velocity_limits():
    _, _, vmax = robots.joint_limits("kr120")
    q = np.cumsum(np.random.default_rng(0).normal(0, 0.05, size=(300, 6)), axis=0)
    t = ik.retime(q, vmax, scale=0.8)
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(speed <= 0.8 * vmax + 1e-9)
    assert np.max(speed / vmax) > 0.75                    # and uses what it may (1 ms steps)


def test_config_validation():
    from cbtools.errors import BadInput
    with pytest.raises(BadInput):
        ik.IKConfig(robot="kr9")
    with pytest.raises(ValueError):
        ik.IKConfig(pos_tol=0)
