"""Twin-vs-physical analysis over arrays (Tables 4.1-4.4): lag, joint and end-effector
errors, latency statistics and message accounting. No files, no CLI."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Stream:
    """A joint stream: t_ns (N,) int64 sorted, q (N, J) rad or m, names (J,)."""

    t_ns: np.ndarray
    q: np.ndarray
    names: tuple[str, ...]


def _interp(t_query_s: np.ndarray, t_s: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_query_s, t_s, q[:, j]) for j in range(q.shape[1])], axis=1)


def _overlap(tv_s, tp_s, lag_s):
    """Mask of physical samples whose lag-shifted time lies inside the virtual stream."""
    shifted = tp_s - lag_s
    return (shifted >= tv_s[0]) & (shifted <= tv_s[-1])


def _cost(tv_s, qv, tp_s, qp, scale, lag_s) -> float:
    m = _overlap(tv_s, tp_s, lag_s)
    if m.sum() < 2:
        return np.inf
    e = (qp[m] - _interp(tp_s[m] - lag_s, tv_s, qv)) / scale
    return float(np.mean(e * e))


def estimate_lag(virtual: Stream, physical: Stream, max_lag_s: float = 1.0) -> float:
    """Lag tau (s) minimising mean |q_p(t) - q_v(t - tau)|^2 (per-joint normalised).

    Coarse 2 ms grid over [0, max_lag_s], then a 0.05 ms grid around the best. Returns 0 for
    a stream that does not move (the lag is unobservable).
    """
    tv = (virtual.t_ns - virtual.t_ns[0]) * 1e-9
    tp = (physical.t_ns - virtual.t_ns[0]) * 1e-9
    qv, qp = np.asarray(virtual.q, float), np.asarray(physical.q, float)
    span = np.ptp(qv, axis=0)
    if not np.any(span > 1e-9) or len(tv) < 2:
        return 0.0
    scale = np.where(span > 1e-9, span, np.inf)
    stride = max(1, len(tp) // 4000)
    tps, qps = tp[::stride], qp[::stride]
    grid = np.arange(0.0, max_lag_s + 1e-12, 0.002)
    costs = [_cost(tv, qv, tps, qps, scale, g) for g in grid]
    best = float(grid[int(np.argmin(costs))])
    fine = np.arange(max(0.0, best - 0.003), best + 0.003, 0.00005)
    costs = [_cost(tv, qv, tp, qp, scale, g) for g in fine]
    return float(fine[int(np.argmin(costs))])


def joint_errors(virtual: Stream, physical: Stream, lag_s: float) -> np.ndarray:
    """|q_p(t) - q_v(t - lag)| on the physical timestamps inside the overlap: (M, J)."""
    tv = (virtual.t_ns - virtual.t_ns[0]) * 1e-9
    tp = (physical.t_ns - virtual.t_ns[0]) * 1e-9
    m = _overlap(tv, tp, lag_s)
    qv_at = _interp(tp[m] - lag_s, tv, np.asarray(virtual.q, float))
    return np.abs(np.asarray(physical.q, float)[m] - qv_at)


def aligned_pairs(virtual: Stream, physical: Stream, lag_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(q_v(t - lag), q_p(t)) on the physical timestamps inside the overlap, each (M, J)."""
    tv = (virtual.t_ns - virtual.t_ns[0]) * 1e-9
    tp = (physical.t_ns - virtual.t_ns[0]) * 1e-9
    m = _overlap(tv, tp, lag_s)
    return _interp(tp[m] - lag_s, tv, np.asarray(virtual.q, float)), np.asarray(physical.q, float)[m]


def latency_stats(sent_ns: np.ndarray, received_ns: np.ndarray) -> dict:
    """Latency in ms: count, min, avg, max, p50, p99."""
    d = (np.asarray(received_ns, np.int64) - np.asarray(sent_ns, np.int64)) * 1e-6
    if d.size == 0:
        return {"count": 0, "min": None, "avg": None, "max": None, "p50": None, "p99": None}
    return {"count": int(d.size), "min": float(d.min()), "avg": float(d.mean()), "max": float(d.max()),
            "p50": float(np.percentile(d, 50)), "p99": float(np.percentile(d, 99))}


def message_counts(arrivals: np.ndarray, sent: int | None = None, malformed: int = 0) -> dict:
    """Accounting of one direction from the sequence numbers in arrival order.

    sent: frames the sender sent (None: inferred as max - min + 1 of what arrived).
    lost = sent - distinct received; duplicated = received - distinct; out_of_order =
    arrivals older than one already seen (duplicates excluded).
    """
    a = np.asarray(arrivals, dtype=np.int64)
    distinct = int(np.unique(a).size)
    seen: set[int] = set()
    ooo, high = 0, -1
    for s in a.tolist():
        if s in seen:
            continue
        if s < high:
            ooo += 1
        seen.add(s)
        high = max(high, s)
    if sent is None:
        sent = int(a.max() - a.min() + 1) if a.size else 0
    return {"sent": int(sent), "received": int(a.size), "lost": max(0, int(sent) - distinct),
            "duplicated": int(a.size - distinct), "out_of_order": ooo, "malformed": int(malformed)}


@dataclass
class TwinAnalysis:
    lag_ms: float
    lag_compensated: bool
    joints: dict = field(default_factory=dict)
    ee_mm: dict | None = None
    latency_ms: dict = field(default_factory=dict)
    messages: dict = field(default_factory=dict)
    samples: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"lag_ms": self.lag_ms, "lag_compensated": self.lag_compensated, "joints": self.joints,
                "ee_mm": self.ee_mm, "latency_ms": self.latency_ms, "messages": self.messages,
                "samples": self.samples}


def analyze_streams(virtual: Stream, physical: Stream, *, lag_compensation: bool = True,
                    max_lag_s: float = 1.0,
                    fk: Callable[[np.ndarray], np.ndarray] | None = None) -> TwinAnalysis:
    """Joint and end-effector parts of the analysis.

    fk: maps (M, J) joints in ``virtual.names`` order to (M, 3) end-effector positions, m.
    """
    if len(virtual.t_ns) < 2 or len(physical.t_ns) < 2:
        raise ValueError("both joint streams need at least two samples")
    names = [n for n in virtual.names if n in physical.names]
    vi = [virtual.names.index(n) for n in names]
    pi = [physical.names.index(n) for n in names]
    v = Stream(virtual.t_ns, np.asarray(virtual.q)[:, vi], tuple(names))
    p = Stream(physical.t_ns, np.asarray(physical.q)[:, pi], tuple(names))
    lag = estimate_lag(v, p, max_lag_s) if lag_compensation else 0.0
    qv, qp = aligned_pairs(v, p, lag)
    if len(qp) == 0:
        raise ValueError("the virtual and physical joint streams do not overlap in time")
    err = np.abs(qp - qv)
    out = TwinAnalysis(lag_ms=lag * 1e3, lag_compensated=lag_compensation)
    out.joints = {n: {"avg": float(err[:, j].mean()), "max": float(err[:, j].max())} for j, n in enumerate(names)}
    out.samples = {"virtual": int(len(virtual.t_ns)), "physical": int(len(physical.t_ns)), "aligned": int(len(qp))}
    if fk is not None:
        d = np.abs(fk(qp) - fk(qv)) * 1e3
        overall = np.linalg.norm(d, axis=1)
        out.ee_mm = {k: {"avg": float(c.mean()), "max": float(c.max())}
                     for k, c in (("x", d[:, 0]), ("y", d[:, 1]), ("z", d[:, 2]), ("overall", overall))}
    return out
