import numpy as np
import pytest

from cbtools.twin.analysis import (
    Stream,
    align_by_count,
    analyze_streams,
    estimate_lag,
    latency_stats,
    message_counts,
    per_run_stats,
    pose_reached_ns,
)

NAMES = ("A1", "A2", "A3", "A4", "A5", "A6", "E1")


def _synthetic(lag_s=0.047, offset=0.01, rate_v=100.0, rate_p=1000.0, dur=4.0):
    def q(t):
        return np.stack([np.sin(2 * np.pi * (0.3 + 0.1 * j) * t + j) * (0.5 if j < 6 else 0.2)
                         for j in range(7)], axis=1)
    tv = np.arange(0, dur, 1 / rate_v)
    tp = np.arange(0, dur, 1 / rate_p) + 0.0003
    v = Stream((tv * 1e9).astype(np.int64) + 10**12, q(tv), NAMES)
    p = Stream((tp * 1e9).astype(np.int64) + 10**12, q(tp - lag_s) + offset, NAMES)
    return v, p


def test_lag_is_recovered_from_streams_of_different_rates():
    v, p = _synthetic(lag_s=0.047, offset=0.0)
    assert estimate_lag(v, p) == pytest.approx(0.047, abs=2e-4)


def test_errors_after_lag_removal_equal_the_offset_and_the_seeds_errors_are_larger():
    v, p = _synthetic(lag_s=0.047, offset=0.01)
    a = analyze_streams(v, p, lag_compensation=True, fk=lambda q: q[:, :3])
    assert a.lag_ms == pytest.approx(47.0, abs=0.5) and a.lag_compensated
    c = a.compensated
    for n in NAMES:
        assert c["joints"][n]["avg"] == pytest.approx(0.01, abs=5e-4)
        assert c["joints"][n]["max"] == pytest.approx(0.01, abs=2e-3)
    assert c["ee_mm"]["x"]["avg"] == pytest.approx(10.0, abs=0.5)
    assert c["ee_mm"]["overall"]["avg"] == pytest.approx(10.0 * np.sqrt(3), abs=1.0)
    # the default is the seed's: no lag removed (the lag is still estimated, its own figure)
    raw = analyze_streams(v, p)
    assert not raw.lag_compensated and raw.compensated is None and "compensated" not in raw.to_json()
    assert raw.to_json()["lag_compensated"] is False
    assert raw.lag_ms == pytest.approx(47.0, abs=0.5)
    assert all(raw.joints[n]["max"] > 0.03 for n in NAMES)
    assert raw.joints == a.joints                         # the seed's table is the same either way
    assert a.samples["virtual"] == 400 and a.samples["physical"] == 4000 and a.samples["aligned"] == 400


def test_static_streams_have_zero_lag():
    t = np.arange(100, dtype=np.int64) * 10_000_000
    v = Stream(t, np.zeros((100, 7)), NAMES)
    assert estimate_lag(v, v) == 0.0


def test_latency_stats():
    s = latency_stats(np.zeros(100, np.int64), np.arange(1, 101, dtype=np.int64) * 1_000_000)
    assert s["count"] == 100 and s["min"] == 1.0 and s["max"] == 100.0
    assert s["avg"] == pytest.approx(50.5) and s["p50"] == pytest.approx(50.5)
    assert s["p99"] == pytest.approx(99.01)
    assert latency_stats([], [])["p99"] is None


def test_message_counts_lost_duplicated_out_of_order():
    c = message_counts([0, 1, 2, 4, 3, 3, 7, 8], sent=10, malformed=2)
    assert c == {"sent": 10, "received": 8, "lost": 3, "duplicated": 1, "out_of_order": 1, "malformed": 2}
    assert message_counts([5, 6, 8])["lost"] == 1


# -- the seed's definitions, by hand ---------------------------------------------------------

def _s(t_s, q):
    return Stream((np.asarray(t_s, float) * 1e9).astype(np.int64), np.asarray(q, float).reshape(len(t_s), -1),
                  ("A1",))


def test_align_by_count_gives_one_physical_sample_per_virtual_one_no_lag_removed():
    v = _s([0, 1, 2], [0.0, 1.0, 2.0])
    # 0.5 s before and 2.5 s after the virtual span are outside it; inside: 5 samples, uniform,
    # so the pick is every other one (0, 2, 4), as picking by count would give
    p = _s([-0.5, 0, 0.5, 1, 1.5, 2, 2.5], [9.0, 0.0, 0.2, 0.6, 1.1, 1.5, 2.0])
    qv, qp = align_by_count(v, p)
    assert qv[:, 0].tolist() == [0.0, 1.0, 2.0]
    assert qp[:, 0].tolist() == [0.0, 0.6, 1.5]
    a = analyze_streams(v, p)                      # errors 0, 0.4, 0.5
    assert a.joints["A1"]["avg"] == pytest.approx(0.3)
    assert a.joints["A1"]["max"] == pytest.approx(0.5)
    assert a.samples == {"virtual": 3, "physical": 7, "aligned": 3}
    # a physical record with a gap (a stalled PLC): the pick is by time, not by index
    p = _s([0, 0.1, 0.2, 0.3, 0.4, 1.05, 2], [0.0, 0.1, 0.2, 0.3, 0.4, 0.9, 1.8])
    assert align_by_count(v, p)[1][:, 0].tolist() == [0.0, 0.9, 1.8]


def test_per_run_means_and_their_average_max_min():
    # two streams, two runs: run 0 frames took 1, 2, 3 ms (mean 2), run 1 took 4, 8 ms (mean 6)
    s = per_run_stats([np.array([1.0, 2.0, 3.0]), np.array([4.0, 8.0]), np.array([])])
    assert s["runs"] == 2 and s["frames"] == 5
    assert s["avg"] == pytest.approx(4.0)          # (2 + 6) / 2, not the frame mean 3.6
    assert s["max"] == pytest.approx(6.0) and s["min"] == pytest.approx(2.0)
    assert s["frame_p50"] == pytest.approx(3.0) and s["frame_max"] == 8.0
    assert per_run_stats([])["avg"] is None


def test_vtop_stops_when_the_physical_robot_reports_the_pose_reached_not_at_the_ack():
    ms = 1_000_000
    # commands: 0.00 rad at t=0, 0.10 rad at t=10 ms
    cmd_t = np.array([0, 10 * ms])
    cmd_q = np.array([[0.0], [0.1]])
    # states every 4 ms: the robot is at 0 until 12 ms, then ramps 0.03 rad per state
    st_t = np.arange(1, 60, 4) * ms                 # 1, 5, 9, 13, ... ms
    st_q = np.array([[0.0] if t <= 12 * ms else [min(0.1, 0.03 * ((t - 12 * ms) // (4 * ms) + 1))]
                     for t in st_t])
    r = pose_reached_ns(cmd_t, cmd_q, st_t, st_q, np.array([1e-3]))
    assert r[0] == 1 * ms                          # already there: the first state after sending
    # 13 ms: 0.03, 17: 0.06, 21: 0.09, 25: 0.10 -> reached at 25 ms, i.e. 15 ms after sending
    assert r[1] == 25 * ms
    # a pose passed between two states (0.05 between 0.03 and 0.06) counts at the later report
    r = pose_reached_ns(np.array([10 * ms]), np.array([[0.05]]), st_t, st_q, np.array([1e-3]))
    assert r[0] == 17 * ms
    # never reached within the states that follow: -1
    r = pose_reached_ns(np.array([10 * ms]), np.array([[0.5]]), st_t, st_q, np.array([1e-3]))
    assert r[0] == -1


def test_table_41_groups_frames_by_trajectory_run_and_skips_incomplete_runs():
    from types import SimpleNamespace

    from cbtools.twin.report import transmission

    ms = 1_000_000
    # VtoV: five frames; run 0 = seqs 0-2 (1, 2, 3 ms), run 1 = seqs 3-4 (5, 7 ms), run 2 cut short
    rows = np.array([[0, 0, 1 * ms], [1, 10 * ms, 12 * ms], [2, 20 * ms, 23 * ms],
                     [3, 30 * ms, 35 * ms], [4, 40 * ms, 47 * ms], [5, 50 * ms, 150 * ms]], np.int64)
    runs = [{"run": 0, "first_seq": 0, "last_seq": 2, "complete": True},
            {"run": 1, "first_seq": 3, "last_seq": 4, "complete": True},
            {"run": 2, "first_seq": 5, "last_seq": 5, "complete": False}]
    run = SimpleNamespace(params={"peer": "virtual"}, latency={"command": rows}, runs=runs)
    t = transmission(run)
    assert t["runs"] == 2 and t["frames"] == 5
    assert t["avg"] == pytest.approx((2.0 + 6.0) / 2)
    assert t["max"] == pytest.approx(6.0) and t["min"] == pytest.approx(2.0)
    run.runs = None                                  # no /twin/runs: the whole log is one run
    t = transmission(run)
    assert t["runs"] == 1 and t["avg"] == pytest.approx((1 + 2 + 3 + 5 + 7 + 100) / 6)
