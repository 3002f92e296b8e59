"""The scripted expert: variability within the stated bounds, collision-free, deterministic."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cbtools.errors import BadInput
from cbtools.lfd.demos import expert
from cbtools.sim import ceiling as C


@pytest.fixture(scope="module")
def demos():
    return expert.collect_demos(seed=0)


def test_twelve_demos_with_human_variability(demos):
    assert len(demos) == 12
    assert sorted({d.target for d in demos}) == sorted(C.DEMO_TARGETS)
    counts = [len(d.t_ns) for d in demos]
    assert all(2000 <= c <= 6000 for c in counts) and len(set(counts)) == 12
    durations = [(d.t_ns[-1] - d.t_ns[0]) / 1e9 for d in demos]
    assert np.std(durations) > 0.5                       # different speeds and pauses
    for d in demos:
        assert np.all(np.diff(d.t_ns) >= 0)
        np.testing.assert_allclose(np.linalg.norm(d.poses[:, 3:], axis=1), 1.0, atol=1e-9)
    # recorded one after another on one clock
    starts = [d.t_ns[0] for d in demos]
    assert starts == sorted(starts) and all(a[-1] < b[0] for a, b in zip([d.t_ns for d in demos][:-1],
                                                                         [d.t_ns for d in demos][1:]))


def test_idle_pauses_are_recorded(demos):
    # an idle human: stretches of at least 0.3 s in which the tile moves less than 1 cm
    found = 0
    for d in demos:
        t = d.t_ns / 1e9
        for i in range(0, len(t) - 1, 50):
            j = np.searchsorted(t, t[i] + 0.3)
            if j < len(t) and np.linalg.norm(d.poses[j, :3] - d.poses[i, :3]) < 0.01:
                found += 1
                break
    assert found >= 6


def test_tremor_is_a_few_mm_and_one_to_two_degrees():
    cell = C.site((2, 0))
    style = expert.ExpertStyle()
    rng = np.random.default_rng(3)
    key, names = expert.keyframes(cell, expert.nominal_start(cell), 0, 55.0, 45.0)
    quiet = expert.ExpertStyle(pos_noise_m=0.0, rot_noise_deg=0.0)
    t0, clean = expert.sample_motion(key, names, np.random.default_rng(3), quiet)
    t1, noisy = expert.sample_motion(key, names, rng, style)
    np.testing.assert_array_equal(t0, t1)                # same draws for the timeline
    dp = np.linalg.norm(noisy[:, :3] - clean[:, :3], axis=1) * 1000
    da = (Rotation.from_quat(noisy[:, 3:]) * Rotation.from_quat(clean[:, 3:]).inv()).magnitude()
    core = slice(0, int(0.6 * len(dp)))                  # before the careful placement
    assert 1.5 < np.sqrt(np.mean(dp[core] ** 2)) < 8.0
    assert 1.0 < np.degrees(np.sqrt(np.mean(da[core] ** 2) / 1.0)) < 4.0


def test_demos_are_collision_free_and_end_in_their_cell(demos):
    for d in demos:
        cell = C.site(d.target)
        assert not expert.collides(cell, d.poses, margin=0.0)
        rest = d.poses[-1]
        assert np.linalg.norm(rest[:2] - cell.target_center()[:2]) < 0.003
        assert 0 < rest[2] - cell.target_center()[2] < 0.004
        # the tile passes the opening tilted: somewhere it is tilted by more than 40 deg
        tilt = np.degrees(np.arccos(np.clip(Rotation.from_quat(d.poses[:, 3:]).as_matrix()[:, 2, 2], -1, 1)))
        assert tilt.max() > 40


def test_seeded_and_deterministic():
    a = expert.collect_demos(targets=((2, 0),), per_target=2, seed=5)
    b = expert.collect_demos(targets=((2, 0),), per_target=2, seed=5)
    c = expert.collect_demos(targets=((2, 0),), per_target=2, seed=6)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.poses, y.poses)
        np.testing.assert_array_equal(x.t_ns, y.t_ns)
    assert not np.array_equal(a[0].poses[:100], c[0].poses[:100])


@pytest.mark.parametrize("target", [(3, 1), (2, 2), (1, 2)])
def test_expert_goes_round_a_duct(target):
    cell = C.site(target)
    start = expert.nominal_start(cell)
    key0, _ = expert.keyframes(cell, start, 0, 55.0, expert.SIDES[0][1])
    assert expert.collides(cell, expert._dense_path(key0))    # the demonstrated way hits the duct
    d = expert.expert_demo(cell, start, np.random.default_rng(0))
    assert d.side == 1 and not expert.collides(cell, d.poses, margin=0.0)


def test_blocked_cell_is_bad_input():
    cell = C.CellSpec(target=(2, 0), obstacles=(C.duct_over(2, 0, bottom=0.12),))
    with pytest.raises(BadInput, match=r"cell \(2, 0\).*duct_2_0"):
        expert.expert_demo(cell, None, np.random.default_rng(0), max_tries=3)


def test_realistic_cell_insertion_is_wrist_friendly():
    # the steep in-plane insertion of the simple cell carries the gripper / wrist into the
    # grid once every link is checked; the low insertion clears tile and arm (docs/lfd.md)
    cell = C.site((2, 0), "realistic")
    start = expert.nominal_start(cell)
    steep, _ = expert.keyframes(cell, start, 0, 55.0, 45.0)
    hit = expert.arm_hits(cell, expert._dense_path(steep))
    assert hit.startswith(("link_", "gripper-"))
    low, names = expert.keyframes_low(cell, start, 0, 22.0, 45.0)
    path = expert._dense_path(low)
    assert "lift" in names and not expert.collides(cell, path) and expert.arm_hits(cell, path) == ""


def test_realistic_demos_are_executable_by_the_arm():
    cell = C.site((2, 1), "realistic")
    rng = np.random.default_rng(1)
    style = expert.ExpertStyle(rot_drift_deg=C.ROT_DRIFT_DEG["realistic"])
    for _k in range(2):
        d = expert.expert_demo(cell, expert.nominal_start(cell) + rng.normal(0, 0.04, 3), rng, style)
        assert not expert.collides(cell, d.poses, margin=0.0)
        assert expert.arm_hits(cell, d.poses, step_m=0.002) == ""
        tilt = np.degrees(np.arccos(np.clip(Rotation.from_quat(d.poses[:, 3:]).as_matrix()[:, 2, 2], -1, 1)))
        assert 18 < tilt.max() < 30                      # the low insertion, not the steep one
        assert np.linalg.norm(d.poses[-1, :2] - cell.target_center()[:2]) < 0.003
