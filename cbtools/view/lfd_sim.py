"""Rerun renderers of the simulated LfD cell: trials coloured by outcome, method summaries.

A TrialResult is drawn as its start and target joined by a line, green for a success, red
for a collision, orange for a tile outside the threshold, grey for an unreachable pose, and
the target cell's outline; a TrialSummary becomes a success-rate scalar per method.
"""

from __future__ import annotations

import numpy as np

from cbtools.lfd import sim_names as N
from cbtools.view.registry import renderer

OUTCOME_COLORS = {"": (40, 200, 80), "collision": (230, 40, 40), "threshold": (255, 160, 0),
                  "unreachable": (140, 140, 140)}
"""RGB per failure_reason ("" = success)."""


def outcome_color(failure_reason: str) -> tuple[int, int, int]:
    return OUTCOME_COLORS.get(failure_reason, (200, 0, 200))


def _xyz(p) -> list[float]:
    return [float(p.x), float(p.y), float(p.z)]


@renderer(N.TRIAL_TYPE)
def draw_trial(rr, entity: str, msg, log_time_ns: int) -> None:
    from cbtools.sim import ceiling as C

    color = outcome_color(msg.failure_reason)
    base = f"{entity}/{int(msg.trial)}"
    start, target = _xyz(msg.start), _xyz(msg.target)
    label = "success" if msg.success else msg.failure_reason
    if np.isfinite(start).all():
        rr.log(f"{base}/path", rr.LineStrips3D([[start, target]], colors=[color], radii=0.004))
        rr.log(f"{base}/start", rr.Points3D([start], colors=[color], radii=0.012, labels=[label]))
    c = C.cell_center(*[int(v) for v in msg.target_cell])
    h = C.CLEAR_OPENING / 2
    outline = [[c[0] - h, c[1] - h, c[2]], [c[0] + h, c[1] - h, c[2]], [c[0] + h, c[1] + h, c[2]],
               [c[0] - h, c[1] + h, c[2]], [c[0] - h, c[1] - h, c[2]]]
    rr.log(f"{entity}/cells/{int(msg.target_cell[0])}_{int(msg.target_cell[1])}",
           rr.LineStrips3D([outline], colors=[(90, 90, 255)], radii=0.003))


@renderer(N.SUMMARY_TYPE)
def draw_summary(rr, entity: str, msg, log_time_ns: int) -> None:
    rr.log(f"/experiment/success_rate/{msg.method}", rr.Scalars(100.0 * float(msg.success_rate)))
    rr.log(f"{entity}/text", rr.TextDocument(
        f"{msg.method} ({msg.phase or 'trials'}): {msg.successes}/{msg.trials} succeeded; "
        f"collision {msg.collisions}, threshold {msg.threshold}, unreachable {msg.unreachable}, "
        f"refined {msg.refined}"))
