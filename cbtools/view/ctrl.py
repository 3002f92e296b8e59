"""The CTRL logs in Rerun (issue 13): source, context, translated and executed frames side by side.

A demonstration video (/video/<demo>/<view>/image_raw), a target scene's first frame (the
context, /scene/<k>/<view>/image_raw), the demonstrations translated into it
(/translated/<k>/<view>/mean/image_raw) and what the camera saw while the policy executed
(/executed/<k>/<view>/image_raw) are images Rerun's own MCAP loader draws; this module adds
the blueprint that lays them out in one row (the first scene that has them), with the
training curves (/train/*) and Table 3.3 (/translation/table) under them.
"""

from __future__ import annotations

import fnmatch

from cbtools.ctrl import names as N
from cbtools.view.registry import blueprint, has, panels, renderer

PREFIXES = ("/video", "/scene", "/translated", "/executed", "/translation")


@renderer("std_msgs/msg/String", topics="/translation/table")
def draw_table3(rr, entity: str, msg, log_time_ns: int) -> None:
    """Table 3.3 as translate printed it, kept in columns."""
    rr.log(entity + "/text", rr.TextDocument(f"```text\n{msg.data}\n```", media_type="text/markdown"))


def _is_ctrl(paths: list[str]) -> bool:
    return any(has(paths, p) for p in PREFIXES)


def _first(paths: list[str], pattern: str) -> str | None:
    hits = sorted(p for p in paths if fnmatch.fnmatchcase(p, pattern))
    return hits[0] if hits else None


def frame_panels(paths: list[str]) -> list[tuple[str, str]]:
    """(entity, title) of the source, context, translated and executed frames to show: the
    iso view where there is one; the first scene that has a translation (else an execution,
    else any scene)."""
    views = [v for v in N.VIEWS if any(f"/{v}/" in p for p in paths)] or list(N.VIEWS)
    view = views[0]
    scenes = sorted({p.split("/")[2] for p in paths if p.startswith("/translated/") and p.count("/") >= 3}
                    or {p.split("/")[2] for p in paths if p.startswith("/executed/") and p.count("/") >= 3}
                    or {p.split("/")[2] for p in paths if p.startswith("/scene/") and p.count("/") >= 3})
    scene = scenes[0] if scenes else "*"
    out = []
    for title, pattern in (("source (a demonstration)", f"/video/*/{view}/image_raw"),
                           (f"context (scene {scene})", f"/scene/{scene}/{view}/image_raw"),
                           ("translated (mean over demos)", f"/translated/{scene}/{view}/mean/image_raw"),
                           ("executed (policy)", f"/executed/{scene}/{view}/image_raw")):
        entity = _first(paths, pattern)
        if entity:
            out.append((entity, title))
    return out


@blueprint("render-demos", "make-scenes", "train-ctrl", "translate", "train-policy", "run-ctrl",
           when=_is_ctrl)
def ctrl_blueprint(rrb, paths: list[str]):
    """One row of frames (source | context | translated | executed), then the learning curves
    and Table 3.3 where the logs have them."""
    row = [rrb.Spatial2DView(origin=e, name=t) for e, t in frame_panels(paths)]
    below = []
    curves = sorted({p.rsplit("/", 1)[0] if p.endswith("/position") else p
                     for p in paths if p.startswith("/train/")})
    if curves:
        below.append(rrb.TimeSeriesView(origin="/train", name="training curves"))
    if "/translation/table/text" in paths:
        below.append(rrb.TextDocumentView(origin="/translation/table/text", name="Table 3.3"))
    parts = []
    if row:
        parts.append(rrb.Horizontal(*row))
    if below:
        parts.append(rrb.Horizontal(*below))
    if not parts:
        parts.append(rrb.Spatial2DView(origin="/"))
    layout = rrb.Vertical(*parts) if len(parts) > 1 else parts[0]
    return rrb.Blueprint(layout, *panels(rrb))
