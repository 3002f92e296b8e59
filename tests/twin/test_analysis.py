import numpy as np
import pytest

from cbtools.twin.analysis import Stream, analyze_streams, estimate_lag, latency_stats, message_counts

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


def test_errors_after_lag_removal_equal_the_offset_and_raw_errors_are_larger():
    v, p = _synthetic(lag_s=0.047, offset=0.01)
    a = analyze_streams(v, p, fk=lambda q: q[:, :3])
    assert a.lag_ms == pytest.approx(47.0, abs=0.5)
    for n in NAMES:
        assert a.joints[n]["avg"] == pytest.approx(0.01, abs=5e-4)
        assert a.joints[n]["max"] == pytest.approx(0.01, abs=2e-3)
    assert a.ee_mm["x"]["avg"] == pytest.approx(10.0, abs=0.5)
    assert a.ee_mm["overall"]["avg"] == pytest.approx(10.0 * np.sqrt(3), abs=1.0)
    raw = analyze_streams(v, p, lag_compensation=False)
    assert raw.lag_ms == 0.0
    assert all(raw.joints[n]["max"] > 0.03 for n in NAMES)
    assert a.samples["virtual"] == 400 and a.samples["physical"] == 4000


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
