"""Execution in pybullet and the verdict of each trial: success, collision, threshold, unreachable."""

import numpy as np
import pytest

from cbtools.lfd.demos import expert
from cbtools.lfd.execution import evaluate as E
from cbtools.lfd.execution import ik
from cbtools.sim import ceiling as C


@pytest.fixture(scope="module")
def solver():
    return ik.IKSolver()


@pytest.fixture(scope="module")
def expert_q(solver):
    cell = C.site((2, 0))
    d = expert.expert_demo(cell, None, np.random.default_rng(11))
    poses = d.poses[np.linspace(0, len(d.poses) - 1, 600).round().astype(int)]
    res = solver.solve(C.tool_from_tile(poses))
    assert res.reachable.all()
    return cell, poses, res.q


def test_the_experts_installation_succeeds(expert_q):
    cell, _, q = expert_q
    (r,) = E.evaluate_trials([E.Trial("expert", 0, cell, q)])
    assert r.success and r.failure_reason == "" and r.collided_with == ""
    assert 0 <= r.non_overlap_cm3 < 30 and r.min_clearance_m > 0
    # the released tile rests on the flanges of its cell
    assert abs(r.rest_pose[2] - cell.target_center()[2]) < 1e-3
    assert np.linalg.norm(r.rest_pose[:2] - cell.target_center()[:2]) < 3e-3


def test_a_level_tile_hits_the_grid(solver, expert_q):
    cell, poses, _ = expert_q
    level = poses.copy()
    level[:, 3:] = [0, 0, 0, 1]                       # same path, orientation never tilted
    res = solver.solve(C.tool_from_tile(level))
    (r,) = E.evaluate_trials([E.Trial("gc", 0, cell, res.q, res.reachable)])
    assert not r.success and r.failure_reason == "collision"
    assert r.collided_with.startswith("bar_") and r.min_clearance_m < 0


def test_a_misplaced_tile_fails_the_threshold(solver, expert_q):
    cell, poses, _ = expert_q
    off = poses.copy()
    # shift the last part of the motion (after the tile is above the plenum) by 8 mm in x
    k = np.flatnonzero(off[:, 2] > C.GRID_Z + 0.1)[-1]
    off[k:, 0] += np.linspace(0.0, 0.008, len(off) - k)
    res = solver.solve(C.tool_from_tile(off))
    (r,) = E.evaluate_trials([E.Trial("gco", 0, cell, res.q, res.reachable)])
    assert r.failure_reason == "threshold"
    # 8 mm along one edge: ~0.8 x 59.5 x 1 = 47.6 cm^3
    assert 40 < r.non_overlap_cm3 < 56


def test_a_duct_in_the_way_is_a_collision(solver):
    cell = C.site((3, 1))                              # duct_3_2 beside it
    start = expert.nominal_start(cell)
    key, _names = expert.keyframes(cell, start, 0, 55.0, expert.SIDES[0][1])
    poses = expert._dense_path(key, 80)
    res = solver.solve(C.tool_from_tile(poses))
    (r,) = E.evaluate_trials([E.Trial("gcot", 0, cell, res.q, res.reachable)])
    assert r.failure_reason == "collision" and r.collided_with == "duct_3_2"


def test_unreachable_is_recorded_never_executed(expert_q):
    cell, _, q = expert_q
    reach = np.ones(len(q), bool)
    reach[-5:] = False
    (r,) = E.evaluate_trials([E.Trial("gcot", 3, cell, q, reach, start=np.array([1.0, 0.0, 1.6]))])
    assert not r.success and r.failure_reason == "unreachable" and r.n_unreachable == 5
    assert np.isnan(r.non_overlap_cm3)
    msg = r.to_msg({"sec": 0, "nanosec": 0})
    assert msg["failure_reason"] == "unreachable" and msg["trial"] == 3 and msg["start"]["z"] == 1.6


def test_two_processes_give_the_same_results(expert_q):
    cell, _, q = expert_q
    trials = [E.Trial("gco", k, cell, q[:: 1 + k % 2]) for k in range(4)]
    one = E.evaluate_trials(trials, E.EvalConfig(processes=1))
    two = E.evaluate_trials(trials, E.EvalConfig(processes=2))
    for a, b in zip(one, two):
        assert (a.trial, a.success, a.failure_reason) == (b.trial, b.success, b.failure_reason)
        assert a.non_overlap_cm3 == pytest.approx(b.non_overlap_cm3, abs=1e-9)


def test_summary_counts_add_up():
    def mk(ok, why):
        return E.TrialResult("gco", 0, ok, why, "", 1.0, 30.0, 0.01, np.zeros(3), np.zeros(3),
                                           (2, 0), 10, 0)
    s = E.summarize([mk(True, ""), mk(False, "collision"), mk(False, "threshold"), mk(False, "unreachable")])
    assert s["trials"] == 4 and s["successes"] == 1 and s["success_rate"] == 0.25
    assert s["collisions"] + s["threshold"] + s["unreachable"] + s["successes"] == s["trials"]


def test_config_validation():
    with pytest.raises(ValueError, match="threshold_cm3"):
        E.EvalConfig(threshold_cm3=0)


def test_a_jump_across_the_flanges_is_still_checked(solver):
    # two waypoints, a level tile 4 cm under and 4 cm over the grid: each pose alone is clear,
    # the motion between them is not (the joint-space interpolation is executed and checked)
    cell = C.site((2, 0))
    c = C.cell_center(2, 0)
    poses = np.array([np.r_[c + [0, 0, -0.04], 0, 0, 0, 1], np.r_[c + [0, 0, 0.04], 0, 0, 0, 1]])
    assert not C.tile_overlaps(poses, cell.boxes()).any()
    res = solver.solve(C.tool_from_tile(poses))
    assert res.reachable.all()
    (r,) = E.evaluate_trials([E.Trial("gc", 0, cell, res.q)])
    assert r.failure_reason == "collision" and r.collided_with.startswith("bar_")
    assert r.n_waypoints == 2
