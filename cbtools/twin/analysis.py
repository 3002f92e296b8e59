"""Twin-vs-physical analysis over arrays (Tables 4.1-4.4): lag, joint and end-effector
errors, latency statistics and message accounting. No files, no CLI."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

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
    """The estimated lag (its own column; removed only in ``compensated``)."""
    lag_compensated: bool
    """Whether ``compensated`` (errors after removing the lag) was computed."""
    joints: dict = field(default_factory=dict)
    """The seed's definition: aligned by sample count, no lag removed."""
    ee_mm: dict | None = None
    compensated: dict | None = None
    """With lag compensation: {"joints", "ee_mm"} on the physical timestamps, virtual shifted by the lag."""
    latency_ms: dict = field(default_factory=dict)
    messages: dict = field(default_factory=dict)
    samples: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = {"lag_ms": self.lag_ms, "lag_compensated": self.lag_compensated,
               "alignment": "one physical sample per virtual sample (nearest in time), no lag removed (seed)",
               "joints": self.joints,
               "ee_mm": self.ee_mm, "latency_ms": self.latency_ms, "messages": self.messages,
               "samples": self.samples}
        if self.compensated is not None:
            out["compensated"] = self.compensated
        return out


def analyze_streams(virtual: Stream, physical: Stream, *, lag_compensation: bool = False,
                    max_lag_s: float = 1.0,
                    fk: Callable[[np.ndarray], np.ndarray] | None = None) -> TwinAnalysis:
    """Joint and end-effector parts of the analysis.

    ``joints`` / ``ee_mm`` follow the seed: the streams aligned by sample count
    (``align_by_count``), no lag removed. The lag is always estimated and reported; with
    ``lag_compensation`` the errors after removing it are added as ``compensated``.
    fk: maps (M, J) joints in ``virtual.names`` order to (M, 3) end-effector positions, m.
    """
    if len(virtual.t_ns) < 2 or len(physical.t_ns) < 2:
        raise ValueError("both joint streams need at least two samples")
    names = [n for n in virtual.names if n in physical.names]
    vi = [virtual.names.index(n) for n in names]
    pi = [physical.names.index(n) for n in names]
    v = Stream(virtual.t_ns, np.asarray(virtual.q)[:, vi], tuple(names))
    p = Stream(physical.t_ns, np.asarray(physical.q)[:, pi], tuple(names))
    lag = estimate_lag(v, p, max_lag_s)
    qv, qp = align_by_count(v, p)
    out = TwinAnalysis(lag_ms=lag * 1e3, lag_compensated=lag_compensation)
    out.joints, out.ee_mm = _errors(qv, qp, names, fk)
    out.samples = {"virtual": int(len(virtual.t_ns)), "physical": int(len(physical.t_ns)), "aligned": int(len(qp))}
    if lag_compensation:
        cv, cp = aligned_pairs(v, p, lag)
        if len(cp) == 0:
            raise ValueError("the virtual and physical joint streams do not overlap in time")
        j, e = _errors(cv, cp, names, fk)
        out.compensated = {"lag_ms": lag * 1e3, "joints": j, "ee_mm": e, "aligned": int(len(cp))}
    return out


# -- the seed's definitions (section 4.5.2) ---------------------------------------------------

def align_by_count(virtual: Stream, physical: Stream) -> tuple[np.ndarray, np.ndarray]:
    """The seed's alignment for Tables 4.2-4.4: "results are first aligned to obtain the same
    numbers of data from two robots"; no lag is removed. Each virtual sample is paired with the
    physical sample nearest to it in time, among those inside the virtual stream's span (the
    trajectory execution): N virtual samples give N pairs. For two uniformly sampled records
    of one span (a real-time PLC) this is picking the physical samples evenly by index; our
    simulated PLC and virtual robot share CPU cores and are not uniform, so the pick is by
    time. Returns (q_v (N, J), q_p (N, J))."""
    m = (physical.t_ns >= virtual.t_ns[0]) & (physical.t_ns <= virtual.t_ns[-1])
    tp = np.asarray(physical.t_ns, np.int64)[m]
    qp = np.asarray(physical.q, float)[m]
    if len(qp) == 0:
        raise ValueError("the virtual and physical joint streams do not overlap in time")
    tv = np.asarray(virtual.t_ns, np.int64)
    hi = np.clip(np.searchsorted(tp, tv, side="left"), 0, len(tp) - 1)
    lo = np.clip(hi - 1, 0, len(tp) - 1)
    idx = np.where(np.abs(tp[lo] - tv) <= np.abs(tp[hi] - tv), lo, hi)
    return np.asarray(virtual.q, float), qp[idx]


def _errors(qv, qp, names, fk) -> tuple[dict, dict | None]:
    err = np.abs(qp - qv)
    joints = {n: {"avg": float(err[:, j].mean()), "max": float(err[:, j].max())} for j, n in enumerate(names)}
    ee = None
    if fk is not None:
        d = np.abs(fk(qp) - fk(qv)) * 1e3
        overall = np.linalg.norm(d, axis=1)
        ee = {k: {"avg": float(c.mean()), "max": float(c.max())}
              for k, c in (("x", d[:, 0]), ("y", d[:, 1]), ("z", d[:, 2]), ("overall", overall))}
    return joints, ee


def per_run_stats(per_frame_ms: list[np.ndarray]) -> dict:
    """Table 4.1's statistic: one value per trajectory run (the mean of its frames' times);
    avg / max / min are over those run means. The per-frame p50 / p99 / max over all frames
    are extra columns. Runs without frames are skipped."""
    runs = [np.asarray(v, float) for v in per_frame_ms if len(v)]
    if not runs:
        return {"runs": 0, "frames": 0, "avg": None, "max": None, "min": None,
                "frame_p50": None, "frame_p99": None, "frame_max": None}
    means = np.array([r.mean() for r in runs])
    allf = np.concatenate(runs)
    return {"runs": int(len(runs)), "frames": int(allf.size), "avg": float(means.mean()),
            "max": float(means.max()), "min": float(means.min()),
            "frame_p50": float(np.percentile(allf, 50)), "frame_p99": float(np.percentile(allf, 99)),
            "frame_max": float(allf.max())}


def pose_reached_ns(cmd_t: np.ndarray, cmd_q: np.ndarray, st_t: np.ndarray, st_q: np.ndarray,
                    tol: np.ndarray, max_states: int = 256, chunk: int = 512) -> np.ndarray:
    """For each command (sent at cmd_t[k], joints cmd_q[k]): the arrival time of the first
    physical state that reports the commanded pose reached, -1 if none of the next
    ``max_states`` states does. Reached: every joint within ``tol`` (per joint) of the
    command, or the straight segment between two states received after the send passes
    within ``tol`` of it (a robot moving faster than one tolerance per state period passes
    the pose between two reports; the later report is the one that says so)."""
    cmd_t = np.asarray(cmd_t, np.int64)
    st_t = np.asarray(st_t, np.int64)
    cmd_q, st_q = np.asarray(cmd_q, float), np.asarray(st_q, float)
    out = np.full(len(cmd_t), -1, np.int64)
    if len(st_t) == 0 or len(cmd_t) == 0:
        return out
    tol = np.asarray(tol, float)
    first = np.searchsorted(st_t, cmd_t, side="left")
    W = min(max_states, len(st_t))
    for a in range(0, len(cmd_t), chunk):
        f = first[a:a + chunk]
        idx = f[:, None] + np.arange(W)[None, :]                  # (K, W) state indices
        valid = idx < len(st_t)
        idx = np.minimum(idx, len(st_t) - 1)
        c = cmd_q[a:a + chunk][:, None, :]                         # (K, 1, J)
        q = st_q[idx]                                               # (K, W, J)
        near = np.all(np.abs(q - c) <= tol, axis=2)
        p0 = q[:, :-1]
        d = q[:, 1:] - p0
        dd = np.sum(d * d, axis=2)
        s = np.clip(np.sum((c - p0) * d, axis=2) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        closest = p0 + s[..., None] * d
        seg = np.all(np.abs(closest - c) <= tol, axis=2)            # segment j-1 -> j, both after send
        hit = near.copy()
        hit[:, 1:] |= seg
        hit &= valid
        any_hit = hit.any(axis=1)
        j = np.argmax(hit, axis=1)
        k = np.flatnonzero(any_hit)
        out[a + k] = st_t[idx[k, j[k]]]
    return out
