"""The report of lfd-experiment: Tables 3.4 / 3.5 (the GC rows and the CTRL rows) and Table 3.3
(the translations), the CTRL rows read back from run-ctrl and translate *logs*.

`lfd-experiment` takes, beside the demonstration logs, any run-ctrl log (TrialResult on
/trials/ctrl/result, phase 1, and /trials/ctrl_new/result, phase 2) and any translate log
(TranslationResult on /translation/result); their rows join the GC rows of Tables 3.4 / 3.5 and
Table 3.3 is printed above them. Nothing is recomputed here: the trials were executed and
scored by run-ctrl with the same rule as the other methods (cbtools.lfd.execution.evaluate).
The logs are matched by topic and message type (`cbtools.lfd.names`), never by CTRL's code;
translate writes its own Table 3.3 with `format_table3`.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from cbtools.errors import BadInput
from cbtools.lfd import names as N
from cbtools.lfd.experiment.experiment import EXTRA1, EXTRA2, PHASE1, PHASE2

CTRL1, CTRL2 = (N.CTRL_METHOD[1],), (N.CTRL_METHOD[2],)
"""The visual method's rows (issue 13): run-ctrl's trials, read from its log by lfd-experiment."""
CTRL_TRIAL_TOPICS = {N.TRIAL_TOPIC.format(method=m): m for m in CTRL1 + CTRL2}
"""run-ctrl's TrialResult topics -> the row (method) they fill."""
MEAN = "mean"
"""The translation source Table 3.3 counts: the mean over demonstrations (translate's
/translated/<scene>/<view>/mean/...)."""
SEED_TABLE3 = {"bottom": (6, 9), "iso": (8, 7), "overall": (14, 16)}
"""Table 3.3 of the seed: (success, failure) of the translations on held-out scenes."""
ROWS = (("bottom", "Bottom view"), ("iso", "Iso view"), ("overall", "Overall"))
PAPER_RATE = {"gco": 98.0, "gco1": 75.3, "gc": 16.0, "gcot": 82.0, "gct": 3.0, "ctrl": 71.3, "ctrl_new": 66.0}
"""The paper's success rates, %: Tables 3.4 and 3.5; its GCO row (75.3%) is one critical
orientation, and §3.6.4 reports 98.0% with several."""
PAPER_COUNTS = {"gco": (147, 3), "gco1": (113, 37), "gc": (24, 126), "gcot": (82, 18), "gct": (3, 97),
                "ctrl": (107, 43), "ctrl_new": (66, 34)}
"""The paper's (successes, failures) per row (Tables 3.4, 3.5; GCO several: §3.6.4, 34 of the
37 resolved)."""


# ----------------------------------------------------------------------------- the CTRL logs

def ctrl_kinds(path: Path) -> tuple[bool, bool]:
    """(has CTRL trial results, has translation results) of the log at `path`."""
    from cbtools.log import LogReader

    with LogReader(path) as r:
        topics = set(r.topics())
    return bool(topics & set(CTRL_TRIAL_TOPICS)), N.TRANSLATION_TOPIC in topics


def _point(p) -> np.ndarray:
    return np.array([float(p.x), float(p.y), float(p.z)])


def read_trials(paths: list[Path]) -> dict[str, list]:
    """{'ctrl': [TrialResult...], 'ctrl_new': [...]} from run-ctrl logs, in trial order."""
    from cbtools.lfd.execution.evaluate import FAILURES, TrialResult
    from cbtools.log import LogReader

    out: dict[str, list] = {}
    for path in paths:
        with LogReader(path) as r:
            for topic, method in CTRL_TRIAL_TOPICS.items():
                if topic not in r.topics():
                    continue
                r.require(topic, N.TRIAL_TYPE)
                for m in r.messages(topic):
                    x = m.msg
                    reason = str(x.failure_reason)
                    if reason and reason not in FAILURES:
                        raise BadInput(f"{path}: topic '{topic}': failure_reason {reason!r} is not one of "
                                       f"{', '.join(FAILURES)}")
                    out.setdefault(method, []).append(TrialResult(
                        method=method, trial=int(x.trial), success=bool(x.success), failure_reason=reason,
                        collided_with=str(x.collided_with), non_overlap_cm3=float(x.non_overlap_cm3),
                        threshold_cm3=float(x.threshold_cm3), min_clearance_m=float(x.min_clearance_m),
                        start=_point(x.start), target=_point(x.target),
                        target_cell=tuple(int(v) for v in x.target_cell), n_waypoints=int(x.n_waypoints),
                        n_unreachable=int(x.n_unreachable), refined=bool(x.refined)))
    for rows in out.values():
        rows.sort(key=lambda t: t.trial)
    return out


def read_translations(paths: list[Path]) -> list:
    """Every TranslationResult message (decoded) of the translate logs."""
    from cbtools.log import LogReader

    out = []
    for path in paths:
        with LogReader(path) as r:
            if N.TRANSLATION_TOPIC not in r.topics():
                continue
            r.require(N.TRANSLATION_TOPIC, N.TRANSLATION_TYPE)
            out += [m.msg for m in r.messages(N.TRANSLATION_TOPIC)]
    return out


# ----------------------------------------------------------------------------- Table 3.3

def _get(r: Any, key: str):
    return r[key] if isinstance(r, dict) else getattr(r, key)


def _xy(tile) -> tuple[float, float]:
    if isinstance(tile, dict):
        return float(tile["x"]), float(tile["y"])
    if hasattr(tile, "x"):
        return float(tile.x), float(tile.y)
    return float(tile[0]), float(tile[1])


def in_cell(result: Any) -> bool:
    """The read-back tile centre lies within half a module of the target cell's centre in x
    and in y (the cell-level score of the '+' rows)."""
    from cbtools.sim.ceiling import MODULE

    x, y = _xy(_get(result, "tile"))
    ix, iy = (int(v) for v in _get(result, "target_cell"))
    if not (np.isfinite(x) and np.isfinite(y)):
        return False
    return abs(x - MODULE * ix) <= MODULE / 2 and abs(y - MODULE * iy) <= MODULE / 2


def table3_counts(results: Iterable[Any], cell_level: bool = False) -> dict[str, tuple[int, int]]:
    """{'bottom' | 'iso' | 'overall': (success, failure)} over the 'mean' source's results
    (TranslationResult messages, dicts or `Translation`s); cell_level: success = `in_cell`."""
    counts = {k: [0, 0] for k, _ in ROWS}
    for r in results:
        if str(_get(r, "source")) != MEAN:
            continue
        view = str(_get(r, "view"))
        ok = in_cell(r) if cell_level else bool(_get(r, "success"))
        for key in (view, "overall"):
            if key in counts:
                counts[key][0 if ok else 1] += 1
    return {k: (v[0], v[1]) for k, v in counts.items()}


def _rate(s: int, f: int) -> str:
    return f"{100.0 * s / (s + f):.0f}%" if s + f else "-"


def format_table3(results: Iterable[Any], threshold_cm2: float | None = None) -> str:
    """Table 3.3 as text: per view (Bottom, Iso) and overall, Success / Failure / Success rate of
    the translations (the mean over demonstrations, on the held-out scenes given), beside the
    seed's; then a '+' block with the same counts at the cell level."""
    results = list(results)
    if threshold_cm2 is None:
        ths = {float(_get(r, "threshold_cm2")) for r in results}
        threshold_cm2 = ths.pop() if len(ths) == 1 else None
    th = f"non-overlap <= {threshold_cm2:g} cm^2" if threshold_cm2 is not None else "within the threshold"
    group = f"{'':14}{'measured':>32}   |{'the seed':>32}"
    head = (f"{'':14}{'Success':>9}{'Failure':>9}{'Success rate':>14}   "
            f"|{'Success':>9}{'Failure':>9}{'Success rate':>14}")
    title = (f"Table 3.3: translation success on held-out scenes (the mean over demonstrations; "
             f"tile read back from the last translated frame, {th})")
    lines = [title, group, head]

    def block(counts):
        for key, label in ROWS:
            s, f = counts[key]
            ss, sf = SEED_TABLE3[key]
            lines.append(f"{label:14}{s:>9}{f:>9}{_rate(s, f):>14}   |{ss:>9}{sf:>9}{_rate(ss, sf):>14}")

    block(table3_counts(results))
    lines.append("+ cell level (read-back centre within half a module of the target cell's centre "
                 "in x and y; not in the seed):")
    cell = table3_counts(results, cell_level=True)
    for key, label in ROWS:
        s, f = cell[key]
        lines.append(f"+ {label:12}{s:>9}{f:>9}{_rate(s, f):>14}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- Tables 3.4, 3.5

NAMES = {"gco": "GCO (several critical orientations)", "gco1": "GCO (one critical orientation)",
         "gc": "GC (positions only)", "gcot": "GCOT", "gct": "GCT (positions only)",
         "ctrl": "CTRL", "ctrl_new": "CTRL",
         "gco1_min": "+ GCO1, literal min-area insertion", "gc_level": "+ GC, tile held level",
         "gcot_refined": "+ GCOT + refinement (Alg. 4)", "gct_level": "+ GCT, tile held level"}
"""Row labels; '+' marks our extra rows (not in the seed's tables)."""


def format_table(summaries: dict[str, dict], cell: str = "") -> str:
    """The results in the layout of Tables 3.4 and 3.5: the seed's rows by its definitions
    with the paper's counts beside them, then our labelled extra rows ('+')."""
    lines = []
    where = f" [{cell} cell]" if cell else ""
    for title, methods in ((f"Table 3.4  phase 1: start on the GC, demonstrated targets{where}",
                            PHASE1 + CTRL1 + EXTRA1),
                           (f"Table 3.5  phase 2: new start and target locations{where}", PHASE2 + CTRL2 + EXTRA2)):
        rows = [m for m in methods if m in summaries]
        if not rows:
            continue
        lines += [title, f"{'Method':38s} {'Success':>7s} {'Failure':>7s} {'Success Rate':>12s} "
                         f"{'Paper':>13s}  failures (collision/arm/threshold/unreachable), refined"]
        for m in rows:
            s = summaries[m]
            paper = (f"{PAPER_COUNTS[m][0]:3d}/{sum(PAPER_COUNTS[m]):3d} {PAPER_RATE[m]:5.1f}%" if m in PAPER_RATE
                     else f"{'-':>13s}")
            lines.append(f"{NAMES[m]:38s} {s['successes']:7d} {s['trials'] - s['successes']:7d} "
                         f"{100 * s['success_rate']:11.1f}% {paper}  "
                         f"{s['collisions']}/{s['arm_collisions']}/{s['threshold']}/{s['unreachable']}, {s['refined']}")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
