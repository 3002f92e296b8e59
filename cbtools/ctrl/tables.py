"""The CTRL rows of Tables 3.3-3.5 read back from run-ctrl and translate logs (for lfd-experiment).

`lfd-experiment` takes, beside the demonstration logs, any run-ctrl log (TrialResult on
/trials/ctrl/result, phase 1, and /trials/ctrl_new/result, phase 2) and any translate log
(TranslationResult on /translation/result); their rows join the GC rows of Tables 3.4 / 3.5 and
Table 3.3 is printed above them. Nothing is recomputed here: the trials were executed and
scored by run-ctrl with the same rule as the other methods (cbtools.lfd.evaluate).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cbtools.ctrl import names as N
from cbtools.errors import BadInput

CTRL_TRIAL_TOPICS = tuple(N.TRIAL_TOPIC.values())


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
    from cbtools.lfd.evaluate import FAILURES, TrialResult
    from cbtools.log import LogReader

    out: dict[str, list] = {}
    for path in paths:
        with LogReader(path) as r:
            for topic in CTRL_TRIAL_TOPICS:
                if topic not in r.topics():
                    continue
                r.require(topic, "cbtools_msgs/msg/TrialResult")
                for m in r.messages(topic):
                    x = m.msg
                    reason = str(x.failure_reason)
                    if reason and reason not in FAILURES:
                        raise BadInput(f"{path}: topic '{topic}': failure_reason {reason!r} is not one of "
                                       f"{', '.join(FAILURES)}")
                    method = N.TRIAL_METHOD[1] if topic == N.TRIAL_TOPIC[1] else N.TRIAL_METHOD[2]
                    out.setdefault(method, []).append(TrialResult(
                        method=method, trial=int(x.trial), success=bool(x.success), failure_reason=reason,
                        collided_with=str(x.collided_with), non_overlap_cm3=float(x.non_overlap_cm3),
                        threshold_cm3=float(x.threshold_cm3), min_clearance_m=float(x.min_clearance_m),
                        start=_point(x.start), target=_point(x.target),
                        target_cell=tuple(int(v) for v in x.target_cell), n_waypoints=int(x.n_waypoints),
                        n_unreachable=int(x.n_unreachable), refined=bool(x.refined)))
    for method, rows in out.items():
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
