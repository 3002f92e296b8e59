"""Rig kinematics: numpy FK against pybullet, semantic angles, work cycles."""

import numpy as np
import pytest

from cbtools.sim.excavator import KEYPOINTS, make_rig
from cbtools.sim.excavator_tasks import make_cycle


@pytest.mark.parametrize("machine", ["excavator", "kuka-bucket"])
def test_fk_matches_pybullet(machine):
    import pybullet as p

    from cbtools.sim.camera import Pinhole
    from cbtools.sim.excavator_world import World

    rig = make_rig(machine)
    world = World(rig, Pinhole(16, 16))
    try:
        rng = np.random.default_rng(0)
        for _ in range(5):
            sem = np.array([[rng.uniform(-3, 3), *(np.array(rig.poses["carry"]) + rng.uniform(-0.3, 0.3, 3))]])
            q = rig.joint_angles(sem)
            frames = rig.fk(q)
            world.set_joints({k: v[0] for k, v in q.items()})
            for name, idx in world._link_index.items():
                if idx < 0:
                    continue
                pos, orn = p.getLinkState(world.machine, idx, computeForwardKinematics=True,
                                          physicsClientId=world.cid)[4:6]
                R = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
                assert np.allclose(frames[name][0, :3, 3], pos, atol=1e-6), name
                assert np.allclose(frames[name][0, :3, :3], R, atol=1e-6), name
    finally:
        world.close()


@pytest.mark.parametrize("machine", ["excavator", "kuka-bucket"])
def test_semantic_angles_round_trip(machine):
    rig = make_rig(machine)
    for name, (b, s, k) in rig.poses.items():
        sem = np.array([[0.4, b, s, k]])
        assert np.allclose(rig._elevations(rig.joint_angles(sem)), sem, atol=1e-9), name


def test_kuka_bucket_moves_only_four_joints():
    rig = make_rig("kuka-bucket")
    cycle, *_ = make_cycle(rig.poses, np.random.default_rng(1))
    q = rig.joint_angles(cycle.sample(np.linspace(0, cycle.duration, 50)))
    assert np.all(q["A4"] == 0) and np.all(q["A6"] == 0)
    assert all(np.ptp(q[j]) > 0.05 for j in ("A1", "A2", "A3", "A5"))
    # A4 = A6 = 0 keeps the bucket in the arm's vertical plane: all keypoints coplanar with z.
    p = rig.keypoint_positions(q)
    normal = np.cross(p[:, 3] - p[:, 0], [0, 0, 1])
    assert np.allclose(np.einsum("nkj,nj->nk", p - p[:, :1], normal), 0, atol=1e-9)


def test_cycle_is_smooth_and_ends_where_it_starts():
    rig = make_rig("excavator")
    cycle, dig, dump = make_cycle(rig.poses, np.random.default_rng(2))
    t = np.linspace(0, cycle.duration, 4001)
    s = cycle.sample(t)
    assert np.allclose(s[0], s[-1])
    acc = np.diff(s, 2, axis=0) / (t[1] - t[0]) ** 2
    assert np.abs(acc).max() < 5.0  # rad/s^2: no jumps
    assert set(cycle.phase(t)) == {"dig", "swing", "unload"}
    assert abs(dump - dig) > 1.0
    assert len(KEYPOINTS) == 4


def test_shards_give_the_same_log_on_one_or_two_processes(tmp_path):
    from cbtools.log.compare import compare_logs
    from cbtools.stage import run_stage

    params = dict(machine="kuka-bucket", frames=12, triggers=4, size=32, imu_rate=10.0, randomize=True)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    run_stage("collect-excavator", [], a, {**params, "workers": 1}, seed=9)
    run_stage("collect-excavator", [], b, {**params, "workers": 2}, seed=9)
    problems = compare_logs(a, b, 0.0)
    # only the recorded parameters differ (workers); every message is identical
    assert len(problems) == 1 and problems[0].startswith("provenance params") and "workers" in problems[0]
