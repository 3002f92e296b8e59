import numpy as np
import pytest

from cbtools.twin.kinematics import chain
from cbtools.twin.planner import (
    cartesian_path,
    cartesian_waypoints,
    experiment_plan,
    joint_mode,
    random_goals,
    reach_trajectory,
)


def test_joint_mode_reaches_goal_within_velocity_and_acceleration_limits():
    dt = 0.004
    q0 = np.zeros(7)
    q1 = np.array([1.0, -0.5, 0.2, 0, 0, 0, 0.8])
    vmax = np.array([1.0, 1.0, 1.0, 1, 1, 1, 0.5])
    amax = 2 * vmax
    P = joint_mode(q0, q1, vmax, amax, dt)
    np.testing.assert_allclose(P[0], q0, atol=1e-12)
    np.testing.assert_allclose(P[-1], q1, atol=1e-12)
    v = np.diff(P, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    assert np.all(np.abs(v) <= vmax * 1.001)
    assert np.all(np.abs(a) <= amax * 1.05 + 1e-9)
    # the limiting joint (E1: 0.8 m at 0.5 m/s) actually reaches its limit: time-optimal
    assert np.max(np.abs(v[:, 6])) == pytest.approx(0.5, rel=0.02)


def test_cartesian_path_is_a_straight_line_in_space():
    ch = chain("kr120")
    dt = 0.004
    wps = cartesian_waypoints(ch, ch.home, "x", 0.2)
    P = cartesian_path(ch, ch.home, wps, 0.25, dt)
    ee = ch.ee_position(P)
    start = ee[0]
    far = int(np.argmax(ee[:, 0]))
    assert ee[far, 0] - start[0] == pytest.approx(0.2, abs=1e-4)
    np.testing.assert_allclose(ee[:, 1:], np.broadcast_to(start[1:], ee[:, 1:].shape), atol=1e-4)
    np.testing.assert_allclose(ee[-1], start, atol=1e-4)
    speed = np.linalg.norm(np.diff(ee, axis=0), axis=1) / dt
    assert speed.max() <= 0.25 * 1.01


def test_experiments_stay_inside_limits():
    ch = chain("kr120")
    for name in ("reach", "cartesian", "random"):
        P = experiment_plan(ch, name, 0.004, seed=1, n_goals=3)
        assert np.all(P >= ch.lower - 1e-9) and np.all(P <= ch.upper + 1e-9), name
    assert len(reach_trajectory(ch)) == 1500
    g = random_goals(ch, 10, seed=0)
    assert g.shape == (10, 7) and np.ptp(g[:, 6]) > 0          # E1 moves on the kr120
    assert np.all(random_goals(chain("kr5"), 4, seed=0)[:, 6] == 0)
