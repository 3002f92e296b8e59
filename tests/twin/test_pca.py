import numpy as np
import pytest

from cbtools.twin.constants import EV_REPLAN, EV_SILENCE, EV_SILENCE_END, EV_TRIGGER
from cbtools.twin.pca import PcaConfig, Playback, next_pose

THR = PcaConfig(threshold_rad=0.1, threshold_m=0.05).thresholds()


def test_next_pose_below_threshold_passes_next():
    v, nxt = np.zeros(7), np.full(7, 0.01)
    p = np.array([0.0999] * 6 + [0.0499])   # just below each threshold
    out, trig, _ = next_pose(v, p, nxt, THR)
    assert not trig and np.array_equal(out, nxt)


def test_next_pose_above_threshold_holds_virtual():
    v, nxt = np.zeros(7), np.full(7, 0.01)
    p = v.copy(); p[3] = 0.1001
    out, trig, diff = next_pose(v, p, nxt, THR)
    assert trig and np.array_equal(out, v) and diff[3] == pytest.approx(0.1001)
    p = v.copy(); p[6] = 0.06                     # E1 has its own threshold in metres
    assert next_pose(v, p, nxt, THR)[1]


def test_playback_triggers_once_per_step_above_threshold_and_never_below():
    plan = np.linspace(0, 1, 11)[:, None] * np.ones(7)
    pb = Playback(plan, PcaConfig(threshold_rad=0.1, threshold_m=0.5, silence_s=1.0))
    diffs = [0.0, 0.05, 0.099, 0.2, 0.3, 0.15, 0.05, 0.0, 0.101, 0.0]
    expected_triggers = sum(d > 0.1 for d in diffs)
    for k, d in enumerate(diffs):
        phys = pb.virtual + d
        before = pb.index
        cmd = pb.tick(k * 1_000_000, phys, k * 1_000_000)
        if d > 0.1:
            assert pb.index == before and np.array_equal(cmd, plan[before])   # held
        else:
            assert pb.index == before + 1
    trig = [e for e in pb.events if e.event == EV_TRIGGER]
    assert len(trig) == expected_triggers == pb.triggers == 4
    replans = [e for e in pb.events if e.event == EV_REPLAN]
    assert len(replans) == 2                       # one per hold episode, when it resumes
    assert replans[0].duration_ns == 3_000_000


def test_playback_holds_during_silence_and_records_it():
    plan = np.linspace(0, 1, 5)[:, None] * np.ones(7)
    pb = Playback(plan, PcaConfig(silence_s=0.1))
    pb.tick(0, None, None)
    assert pb.index == 0
    pb.tick(10_000_000, plan[0], 10_000_000)
    assert pb.index == 1
    for k in range(5):                             # state stops at t=10 ms
        pb.tick(200_000_000 + k * 1_000_000, plan[0], 10_000_000)
    assert pb.index == 1
    pb.tick(300_000_000, pb.virtual, 300_000_000)
    kinds = [e.event for e in pb.events]
    assert kinds == [EV_SILENCE, EV_SILENCE_END, EV_SILENCE, EV_SILENCE_END]
    assert pb.events[-1].duration_ns == 100_000_000
