"""Helpers shared by every stage command: run a stage from flags, parse common flag forms."""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from cbtools.errors import BadInput


def invoke(stage: str, inputs: Sequence[Path], output: Path, params: dict[str, Any], *,
           force: bool = False, seed: int | None = None, quiet: bool = False) -> dict:
    """Run `stage` from a command: the same path as the pipeline runner. Progress goes to
    stderr, a live bar on a terminal and a line every 30 s into a file (cbtools/pipeline/progress.py)."""
    from cbtools.stage import run_stage

    return run_stage(stage, inputs, output, params, force=force, seed=seed, quiet=quiet)


def parse_time_ns(text: str | None, flag: str = "--start") -> int | None:
    """ns as an integer, or an RFC 3339 timestamp (2026-01-01T00:00:00Z)."""
    if text is None or text == "":
        return None
    if re.fullmatch(r"-?\d+", text):
        return int(text)
    try:
        dt = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise BadInput(f"{flag} '{text}': expected ns or an RFC 3339 time") from None
    return int(dt.timestamp()) * 1_000_000_000 + dt.microsecond * 1000


def parse_vector(text: str, n: int = 3, flag: str = "value") -> tuple[float, ...]:
    """'X,Y,Z' -> floats, naming the flag when it is malformed."""
    parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise BadInput(f"{flag} '{text}': expected {n} comma-separated numbers") from None
    if len(values) != n:
        raise BadInput(f"{flag} '{text}': expected {n} comma-separated numbers")
    return values


def anchored(patterns: Sequence[str]) -> list[re.Pattern]:
    """--include/--exclude regexes, anchored at both ends so /tf does not match /tf_static."""
    out = []
    for p in patterns:
        try:
            out.append(re.compile(rf"^(?:{p})$"))
        except re.error as exc:
            raise BadInput(f"regex '{p}': {exc}") from None
    return out


def select_topics(topics: Sequence[str], include: Sequence[str], exclude: Sequence[str]) -> list[str]:
    inc, exc = anchored(include), anchored(exclude)
    return [t for t in topics
            if (not inc or any(r.match(t) for r in inc)) and not any(r.match(t) for r in exc)]


def use_color() -> bool:
    return "NO_COLOR" not in os.environ
