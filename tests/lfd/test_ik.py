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


# -- bounded on unreachable input (issue 23) ---------------------------------------------------
def _expert_tool(n=1500):
    d = expert.expert_demo(C.site((2, 0)), None, np.random.default_rng(2))
    return C.tool_from_tile(d.poses[np.linspace(0, len(d.poses) - 1, n).round().astype(int)])


@pytest.mark.parametrize("robot", robots.ROBOTS)
def test_reach_bound_is_never_exceeded(robot):
    # the early exit refuses a waypoint only beyond the bound: no configuration gets there
    s = ik.IKSolver(ik.IKConfig(robot=robot))
    lo, hi, _ = robots.joint_limits(robot)
    qs = np.random.default_rng(3).uniform(lo, hi, size=(4000, len(lo)))
    qs[:8] = np.clip(robots.home_position(robot), lo, hi)
    dist = np.linalg.norm(s.fk(qs)[:, :3], axis=1)
    assert dist.max() <= s.reach


def test_reachable_trajectory_takes_no_early_exit(solver):
    res = solver.solve(_expert_tool(300))
    assert res.reachable.all() and not res.out_of_reach.any()


@pytest.mark.parametrize("dx, beyond", [(5.0, 1500), (1.8, None)])
def test_1500_unreachable_waypoints_finish_early_and_all_are_reported(solver, dx, beyond):
    tool = _expert_tool()
    solver.solve(tool)
    reachable_work = solver.work
    far = tool.copy()
    far[:, 0] += dx
    res = solver.solve(far)
    assert not res.reachable.any() and len(res.unreachable_indices) == 1500
    dist = np.linalg.norm(far[:, :3], axis=1)
    np.testing.assert_array_equal(res.out_of_reach, dist > solver.reach + solver.cfg.pos_tol)
    if beyond is not None:
        assert res.out_of_reach.sum() == beyond
    else:                     # 1.8 m: some within the bound, given up on by the stalled polish
        assert 0 < res.out_of_reach.sum() < 1500
    # the early exits: no more solver steps than a reachable trajectory (the full polish of
    # 1,500 waypoints alone would be 200 steps each)
    assert solver.work <= max(reachable_work, 15 * 1500)
    lo, hi, _ = robots.joint_limits("kr120")
    assert np.all(res.q >= lo - 1e-12) and np.all(res.q <= hi + 1e-12)
    assert np.all(res.pos_err[res.out_of_reach] > dist[res.out_of_reach] - solver.reach - 1e-9)


def test_index_ranges():
    from cbtools.lfd.execution.stages import index_ranges

    assert index_ranges(np.arange(1500)) == "waypoints 0-1499"
    assert index_ranges([7]) == "waypoint 7"
    assert index_ranges([0, 1, 2, 5, 9, 10]) == "waypoints 0-2, 5, 9-10"
    assert index_ranges([0, 2, 4, 6, 8, 10]) == "waypoints 0, 2, 4, 6 and 2 more run(s)"


def test_ik_command_reports_1500_unreachable_waypoints_in_one_sentence(cli, tmp_path):
    from cbtools.lfd.demos.logio import pose_msg
    from cbtools.log import LogReader, LogWriter

    d = expert.expert_demo(C.site((2, 0)), None, np.random.default_rng(2))
    tile = d.poses[np.linspace(0, len(d.poses) - 1, 1500).round().astype(int)].copy()
    tile[:, 0] += 1.8
    src, out = tmp_path / "far.mcap", tmp_path / "joints.mcap"
    with LogWriter(src) as w:
        for k, p in enumerate(tile):
            w.write("/trajectory/ee_pose", "geometry_msgs/msg/PoseStamped", pose_msg(k * 10_000_000, p),
                    log_time_ns=k * 10_000_000)
    r = cli("ik", src, "-o", out, "-q")
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("warning: 1500 of 1500 waypoint(s) unreachable (/trajectory/ee_pose "
                               "waypoints 0-1499): ")
    assert " out of reach (more than 3.323 m from the robot's base), " in lines[0]
    assert " not converged (within reach, " in lines[0]
    with LogReader(out) as rd:
        assert rd.require("/trajectory/ik_unreachable").count == 1500
        assert rd.require("/trajectory/joint_states").count == 1500
        texts = [m.msg.data for m in rd.messages("/trajectory/ik_unreachable")]
    assert texts[0].startswith("waypoint 0: ")
    assert {t.split(": ")[1].split(";")[0].split(" (")[0] for t in texts} == {"out of reach", "not converged"}
