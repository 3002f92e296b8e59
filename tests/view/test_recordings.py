"""Each study's recording, as `cbtools view --save` writes it and Rerun reads it back
(`rerun rrd print`): cbtools' drawings on the loader's timeline within the logs' time span,
and a layout whose every view has data."""

from __future__ import annotations

from pathlib import Path

import pytest

from cbtools.log import LogReader
from cbtools.view.check import blueprint_views, query_matches, rrd_contents
from cbtools.view.registry import TIMELINE, blueprint_for, load_renderers
from cbtools.view.render import view_logs

ROOT = Path(__file__).resolve().parents[2]
FIX = ROOT / "fixtures"
STUDIES = {
    "lfd": [FIX / "align/golden.mcap", FIX / "gc/golden.mcap", FIX / "reproduce/golden.mcap",
            FIX / "evaluate/golden.mcap"],
    "pose": [FIX / "annotate/input.mcap", FIX / "annotate/golden.mcap"],
    "twin": [FIX / "twin-analyze/input.mcap"],
}
LOADER_ONLY = ("/__", )  # the loader's own properties, metadata, attachments


@pytest.fixture(scope="module", params=sorted(STUDIES))
def recording(request, tmp_path_factory):
    study = request.param
    rrd = tmp_path_factory.mktemp(f"view-{study}") / f"{study}.rrd"
    view_logs(STUDIES[study], rrd)
    return study, rrd, rrd_contents(rrd)


def _span(paths: list[Path]) -> tuple[int, int]:
    lo, hi = None, None
    for p in paths:
        with LogReader(p) as r:
            for m in r.messages():
                lo = m.log_time_ns if lo is None else min(lo, m.log_time_ns)
                hi = m.log_time_ns if hi is None else max(hi, m.log_time_ns)
    return lo, hi


def _topics(paths: list[Path]) -> set[str]:
    out = set()
    for p in paths:
        with LogReader(p) as r:
            out |= {t.rstrip("/") for t in r.topics()}
    return out


def test_drawings_on_the_loader_timeline_within_the_log_span(recording):
    study, _rrd, contents = recording
    logs = STUDIES[study]
    lo, hi = _span(logs)
    topics = _topics(logs)
    drawn = {e: d for e, d in contents.items() if e not in topics and not e.startswith(LOADER_ONLY)
             and not any(e == t + "/" + s for t in topics for s in ("position", "velocity", "effort"))}
    assert drawn, f"{study}: cbtools drew nothing"
    for entity, d in drawn.items():
        timed = d.rows - d.static_rows
        if timed == 0:
            continue  # a static-only entity (an annotation context, a series style)
        assert TIMELINE in d.spans, f"{study}: {entity} is not on {TIMELINE}: {sorted(d.spans)}"
        first, last = d.spans[TIMELINE]
        assert lo <= first <= last <= hi, f"{study}: {entity} at {first}..{last}, log {lo}..{hi}"
    # the loader's own entities are on the same timeline, same clock
    loader = [d for e, d in contents.items() if e in topics and TIMELINE in d.spans]
    assert loader and all(lo <= d.spans[TIMELINE][0] <= hi for d in loader)


def test_every_view_of_the_layout_has_data(recording):
    study, _rrd, contents = recording
    load_renderers()
    logs = STUDIES[study]
    stages = []
    for p in logs:
        with LogReader(p) as r:
            stages.append((r.provenance() or {}).get("stage"))
    with_data = sorted(e for e, d in contents.items() if d.rows > d.static_rows or
                       e.startswith("/tf"))
    make = blueprint_for(stages, with_data)
    assert make is not None, f"{study}: no blueprint"
    import rerun.blueprint as rrb

    views = blueprint_views(make(rrb, with_data))
    assert views
    for v in views:
        contents_q = v.contents if isinstance(v.contents, list) else [v.contents or "$origin/**"]
        hits = [e for e in with_data if query_matches(contents_q, str(v.origin), e)]
        assert hits, f"{study}: view {v.name!r} ({v.origin}, {contents_q}) shows nothing"




def test_drawn_entities_carry_their_frame(recording):
    study, _rrd, contents = recording
    want = {"pose": {"/camera/image_raw/annotation/keypoints": "camera_optical_image_plane",
                     "/camera/image_raw/annotation/bbox": "camera_optical_image_plane",
                     "/camera/segmentation/classes": "camera_optical_image_plane",
                     "/pose/keypoints3d/keypoints": "camera_optical"},
            "lfd": {"/gc/cylinder/tube": "world", "/trajectory/ee_pose/path": "world",
                    "/aligned/d0/ee_pose/path": "world"},
            "twin": {"/twin/arms/virtual": "world", "/twin/arms/physical": "world"}}[study]
    for entity, frame in want.items():
        assert entity in contents, f"{study}: {entity} not drawn"
        assert contents[entity].frames == {frame}, f"{entity}: {contents[entity].frames}"
    # the image plane is the loader's: the image itself is in it
    if study == "pose":
        assert contents["/camera/image_raw"].frames == {"camera_optical_image_plane"}
