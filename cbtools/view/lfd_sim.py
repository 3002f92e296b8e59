"""Rerun renderers of the simulated LfD cell: trials coloured by outcome, method summaries,
the layout of the LfD study.

A TrialResult is drawn as its start and target joined by a line, green for a success, red
for a collision, magenta for an arm collision, orange for a tile outside the threshold, grey
for an unreachable pose, with the target cell's outline and a line in the trial list; the
executed path of a trial (/trials/<method>/<i>/ee_pose, drawn by lfd.py) takes the same
colour. TrialSummaries fill the success table, /experiment/table keeps its columns."""

from __future__ import annotations

import numpy as np

from cbtools.lfd import names as N
from cbtools.view.registry import blueprint, finisher, has, panels, renderer, state

OUTCOME_COLORS = {"": (40, 200, 80), "collision": (230, 40, 40), "threshold": (255, 160, 0),
                  "unreachable": (140, 140, 140), "arm_collision": (200, 0, 200)}
"""RGB per failure_reason ("" = success)."""


def outcome_color(failure_reason: str) -> tuple[int, int, int]:
    return OUTCOME_COLORS.get(failure_reason, (200, 0, 200))


def _xyz(p) -> list[float]:
    return [float(p.x), float(p.y), float(p.z)]


_outcomes: dict[tuple[str, int], str] = state({})
"""(method, trial) -> failure_reason of the trials drawn so far (the executed paths' colour)."""


def trial_color(method: str, trial: int) -> tuple[int, int, int] | None:
    """The outcome colour of a trial already seen on /trials/<method>/result (else amber-grey)."""
    reason = _outcomes.get((method, trial))
    return outcome_color(reason) if reason is not None else (200, 200, 120)


def _method(entity: str, msg) -> str:
    parts = entity.strip("/").split("/")
    return parts[1] if len(parts) >= 3 and parts[0] == "trials" else str(getattr(msg, "method", ""))


@renderer(N.TRIAL_TYPE)
def draw_trial(rr, entity: str, msg, log_time_ns: int) -> None:
    from cbtools.sim import ceiling as C

    method = _method(entity, msg)
    _outcomes[(method, int(msg.trial))] = str(msg.failure_reason) if not msg.success else ""
    color = outcome_color("" if msg.success else msg.failure_reason)
    header = getattr(msg, "header", None)
    frame = getattr(header, "frame_id", "") or N.WORLD_FRAME

    def log(path, item):  # the frame first, then what is drawn in it
        rr.log(path, rr.CoordinateFrame(frame))
        rr.log(path, item)

    base = f"{entity}/{int(msg.trial)}"
    start, target = _xyz(msg.start), _xyz(msg.target)
    label = "success" if msg.success else msg.failure_reason
    if np.isfinite(start).all() and np.isfinite(target).all():
        log(f"{base}/path", rr.LineStrips3D([[start, target]], colors=[color], radii=0.004))
        log(f"{base}/start", rr.Points3D([start], colors=[color], radii=0.012, labels=[label]))
    c = C.cell_center(*[int(v) for v in msg.target_cell])
    h = C.CLEAR_OPENING / 2
    outline = [[c[0] - h, c[1] - h, c[2]], [c[0] + h, c[1] - h, c[2]], [c[0] + h, c[1] + h, c[2]],
               [c[0] - h, c[1] + h, c[2]], [c[0] - h, c[1] - h, c[2]]]
    log(f"/trials/cells/{int(msg.target_cell[0])}_{int(msg.target_cell[1])}",
        rr.LineStrips3D([outline], colors=[(90, 90, 255)], radii=0.003))
    hit = getattr(msg, "collided_with", "")
    what = "success" if msg.success else msg.failure_reason + (f" ({hit})" if hit else "")
    nan = float("nan")
    rr.log("/trials/list", rr.TextLog(
        f"{method} #{int(msg.trial)}: {what}; cell {tuple(int(v) for v in msg.target_cell)}, "
        f"non-overlap {getattr(msg, 'non_overlap_cm3', nan):.1f} cm3, "
        f"clearance {1000 * getattr(msg, 'min_clearance_m', nan):.0f} mm"
        + (", refined" if getattr(msg, "refined", False) else ""),
        level="INFO" if msg.success else "WARN"))


_summaries: dict[str, str] = state({})


@renderer(N.SUMMARY_TYPE)
def draw_summary(rr, entity: str, msg, log_time_ns: int) -> None:
    """One row per method of the success table (/experiment/summary), rewritten as rows come."""
    _summaries[_method(entity, msg)] = (
        f"| {msg.method} | {msg.phase or '-'} | {msg.successes}/{msg.trials} | "
        f"{100.0 * float(msg.success_rate):.0f}% | {msg.collisions} | {msg.arm_collisions} | "
        f"{msg.threshold} | {msg.unreachable} | {msg.refined} |")
    rows = "\n".join(_summaries[k] for k in sorted(_summaries))
    rr.log("/experiment/summary", rr.TextDocument(
        "| method | phase | succeeded | rate | collision | arm | threshold | unreachable | refined |\n"
        "|---|---|---|---|---|---|---|---|---|\n" + rows, media_type="text/markdown"))


@finisher(N.SUMMARY_TYPE)
def forget_summaries(rr, entity: str) -> None:
    pass  # the table spans every log viewed together


@renderer(N.STRING_TYPE, topics=N.TABLE_TOPIC)
def draw_table(rr, entity: str, msg, log_time_ns: int) -> None:
    """The experiment's printed tables (Tables 3.4, 3.5), kept in columns."""
    rr.log(entity + "/text", rr.TextDocument(f"```text\n{msg.data}\n```", media_type="text/markdown"))


def _is_lfd(paths: list[str]) -> bool:
    return any(has(paths, p) for p in ("/demos", "/aligned", "/gc", "/trajectory", "/trials"))


@blueprint("collect-demos", "align", "gc", "reproduce", "refine", "ik", "evaluate",
           "lfd-experiment", when=_is_lfd)
def lfd_blueprint(rrb, paths: list[str]):
    """The cell in 3D (demos, GC tube, insertion, trajectories and trials by outcome) beside
    the success table and the per-trial list; only the panels whose data is there."""
    import fnmatch

    three_d = [p for p in ("/demos", "/aligned", "/gc", "/trajectory", "/trials") if has(paths, p)]
    contents = [f"+ {p}/**" for p in three_d] + ["- /trials/list", "- /trials/*/summary",
                                                  "- /trajectory/info"]
    if has(paths, "/gc"):  # the GC reproduce carries along is the same tube
        contents.append("- /trajectory/gc/**")
    side = []
    if "/experiment/summary" in paths:
        side.append(rrb.TextDocumentView(origin="/experiment/summary", name="success by method"))
    if "/experiment/table/text" in paths:
        side.append(rrb.TextDocumentView(origin="/experiment/table/text", name="Tables 3.4, 3.5"))
    if "/trials/list" in paths:
        side.append(rrb.TextLogView(origin="/trials/list", name="trials"))
    joints = [p for p in paths if fnmatch.fnmatchcase(p, "*/" + N.JOINTS_SUFFIX + "/position")]
    if joints:
        side.append(rrb.TimeSeriesView(origin=joints[0], name="joints (rad, m)"))
    view = rrb.Spatial3DView(origin="/", contents=contents, name="ceiling-tile cell (world)",
                             spatial_information=rrb.SpatialInformation(
                                 target_frame=N.WORLD_FRAME, show_axes=True),
                             line_grid=rrb.LineGrid3D(visible=True, spacing=0.6))
    layout = rrb.Horizontal(view, rrb.Vertical(*side), column_shares=[3, 2]) if side else view
    return rrb.Blueprint(layout, *panels(rrb))
