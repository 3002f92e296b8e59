"""The trials' log IO: TrialResult per trial and TrialSummary per method on
/trials/<method>/result and /trials/<method>/summary (evaluate, lfd-experiment; run-ctrl
writes the same summary fields), with lfd-experiment's table and a few trial paths.
"""

from __future__ import annotations

from cbtools.errors import CheckFailed
from cbtools.lfd import names as N
from cbtools.lfd.demos.logio import pose_msg
from cbtools.log import stamp
from cbtools.stage import StageContext

SUMMARY_FIELDS = ("trials", "successes", "success_rate", "collisions", "arm_collisions", "threshold", "unreachable",
                  "refined", "mean_non_overlap_cm3")
"""The fields of a TrialSummary taken from `evaluate.summarize` (evaluate, lfd-experiment, run-ctrl)."""


def write_results(ctx: StageContext, by_method: dict, min_success: float = -1.0, phase: dict | None = None,
                  table: str = "", paths: dict | None = None) -> dict:
    """TrialResult per trial + TrialSummary per method (+ the table, + a few trial paths)."""
    from cbtools.lfd.execution import evaluate as E

    figures, t = {}, 0
    with ctx.writer() as w:
        for method, results in by_method.items():
            for r in results:
                t += 1_000_000_000
                w.write(N.TRIAL_TOPIC.format(method=method), N.TRIAL_TYPE, r.to_msg(stamp(t)), log_time_ns=t)
            s = E.summarize(results)
            t += 1_000_000_000
            w.write(N.SUMMARY_TOPIC.format(method=method), N.SUMMARY_TYPE,
                    {"header": {"stamp": stamp(t), "frame_id": N.WORLD_FRAME}, "method": method,
                     "phase": (phase or {}).get(method, ""), **{f: s[f] for f in SUMMARY_FIELDS}},
                    log_time_ns=t)
            figures[f"{method}_success_%"] = round(100 * s["success_rate"], 1)
            if s["refined"]:
                figures[f"{method}_refined"] = s["refined"]
        for (method, index), traj in (paths or {}).items():
            topic = N.TRIAL_PATH_TOPIC.format(method=method, index=index)
            for k, p in enumerate(traj):
                w.write(topic, N.POSE_TYPE, pose_msg(t + k * 10_000_000, p), log_time_ns=t + k * 10_000_000)
        if table:
            w.write(N.TABLE_TOPIC, N.STRING_TYPE, {"data": table}, log_time_ns=t + 1)
    low = {m: v for m, v in figures.items() if m.endswith("_success_%") and 0 <= min_success and v < min_success}
    if low:
        raise CheckFailed(", ".join(f"{m[:-10]} success {v:.1f}% is below --min-success {min_success:g}%"
                                    for m, v in low.items()))
    return figures

