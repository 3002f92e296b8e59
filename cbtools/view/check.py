"""Read a saved recording back with Rerun's own tool (`rerun rrd print -vvv`): which entities
hold data on which timeline, over what span. Used by the view tests and `make screenshots`.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class EntityData:
    rows: int = 0
    static_rows: int = 0
    spans: dict[str, tuple[int, int]] = field(default_factory=dict)
    """timeline -> (first, last) value (ns for timestamps)."""
    columns: set[str] = field(default_factory=set)
    frames: set[str] = field(default_factory=set)
    """Values of its CoordinateFrame (the TF frame it is drawn in)."""


def _time_ns(cell: str) -> int | None:
    cell = cell.strip()
    if not cell or cell == "null":
        return None
    if cell[0].isdigit() and "T" in cell:
        return int(np.datetime64(cell.rstrip("Z"), "ns").astype(np.int64))
    try:
        return int(cell)
    except ValueError:
        return None


def rrd_contents(rrd: Path) -> dict[str, EntityData]:
    """Entity path -> its data rows of the recording (not the blueprint) in `rrd`."""
    rerun = Path(sys.executable).with_name("rerun")
    out = subprocess.run([str(rerun) if rerun.exists() else "rerun", "rrd", "print", "-vvv",
                          str(rrd)], capture_output=True, check=True).stdout
    entities: dict[str, EntityData] = {}
    entity, index_cols, names, in_recording = None, {}, {}, True
    for raw in out.splitlines():
        line = raw.decode("utf-8", "replace")
        if line.startswith("StoreInfo"):
            in_recording = None  # decided by the next store_id line
            continue
        if in_recording is None and ("Recording," in line or "Blueprint," in line):
            in_recording = "Recording," in line
            continue
        if line.startswith("Chunk("):
            entity = line.split(" - ")[1].strip() if " - " in line else None
            index_cols = {}
            continue
        if not in_recording or entity is None or not line.startswith("│ │ "):
            continue
        cells = [c.strip() for c in line[4:].rstrip(" │").split("┆")]
        if cells[0] == "RowId":
            index_cols = dict(enumerate(cells))
            names = dict(index_cols)
        elif cells[0].startswith("row_"):
            d = entities.setdefault(entity, EntityData())
            d.rows += 1
            d.columns |= {n for n in names.values() if ":" in n}
            for i, c in enumerate(cells):
                if names.get(i) == "CoordinateFrame:frame" and c.startswith("["):
                    d.frames.add(c.strip("[]"))
            times = {index_cols.get(i): _time_ns(c) for i, c in enumerate(cells[1:], 1)
                     if index_cols.get(i) in TIMELINE_NAMES}
            if not any(v is not None for v in times.values()):
                d.static_rows += 1
            for name, v in times.items():
                if v is not None:
                    lo, hi = d.spans.get(name, (v, v))
                    d.spans[name] = (min(lo, v), max(hi, v))
        elif line.startswith("│ │ ARROW") or "index_name:" in line:
            for i, c in enumerate(cells):
                if c.startswith("index_name:"):
                    index_cols[i] = c.split(":", 1)[1].strip()
    return entities


TIMELINE_NAMES = {"message_log_time", "message_publish_time", "ros2_timestamp", "log_time",
                  "log_tick", "sample", "trial"}


def query_matches(contents: list[str], origin: str, path: str) -> bool:
    """Whether a view's contents expressions (`+ /a/**`, `- /b`, `$origin/**`) take `path`."""
    keep = False
    for expr in contents:
        expr = expr.strip()
        sign = True
        if expr[:1] in "+-":
            sign = expr[0] == "+"
            expr = expr[1:].strip()
        expr = expr.replace("$origin", origin.rstrip("/"))
        expr = expr if expr.startswith("/") else "/" + expr
        if expr.endswith("/**"):
            base = expr[:-3] or "/"
            hit = path == base or path.startswith(base.rstrip("/") + "/") or base == "/"
        else:
            hit = path == expr.rstrip("/")
        if hit:
            keep = sign
    return keep


def blueprint_views(bp) -> list:
    """Every view of a rerun.blueprint.Blueprint (containers walked)."""
    import rerun.blueprint as rrb

    out, todo = [], list((getattr(bp, "root_container", None) and [bp.root_container]) or [])
    todo += list(getattr(bp, "parts", [])) if not todo else []
    while todo:
        x = todo.pop()
        if isinstance(x, rrb.View):
            out.append(x)
        elif isinstance(x, rrb.Container):
            todo.extend(x.contents)
    return out
