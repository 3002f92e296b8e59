"""Where each domain registers the renderers for its own message types.

>>> from cbtools.view.registry import renderer
>>> @renderer("cbtools_msgs/msg/GeneralizedCylinder")
... def draw(rr, entity, msg, log_time_ns): ...

Standard types (images, TF, poses, joint states) are drawn by Rerun's own MCAP loader;
a renderer is only for `cbtools_msgs` types, or to add a blueprint-friendly extra.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable

Renderer = Callable[..., None]
_RENDERERS: dict[str, list[Renderer]] = {}
_BLUEPRINTS: dict[str, Callable] = {}
_FINISHERS: dict[str, list[Callable]] = {}


def renderer(schema: str, topics: str | list[str] | None = None):
    """Register `fn(rr, entity: str, msg, log_time_ns: int)` for messages of `schema`,
    optionally only on topics matching a glob (or any of several): a standard type's
    renderer then does not make every log's messages of that type decode in Python."""
    from cbtools.log.msgdef import full_name

    patterns = [topics] if isinstance(topics, str) else list(topics or [])

    def deco(fn: Renderer) -> Renderer:
        fn.cbtools_topics = patterns
        _RENDERERS.setdefault(full_name(schema), []).append(fn)
        return fn

    return deco


def applies(fn: Renderer, topic: str) -> bool:
    """Whether a renderer is registered for `topic` (all topics when it gave no glob)."""
    import fnmatch

    patterns = getattr(fn, "cbtools_topics", [])
    return not patterns or any(fnmatch.fnmatchcase(topic, p) for p in patterns)


def finisher(schema: str):
    """Register `fn(rr, entity: str)`, called once per topic of `schema` after its last
    message (to flush what a renderer batched)."""
    from cbtools.log.msgdef import full_name

    def deco(fn: Callable) -> Callable:
        _FINISHERS.setdefault(full_name(schema), []).append(fn)
        return fn

    return deco


def finishers_for(schema: str) -> list[Callable]:
    return _FINISHERS.get(schema, [])


TIMELINE = "message_log_time"
"""The timeline of Rerun's MCAP loader (the messages' log time, as timestamps): every
cbtools drawing is logged on it too, so images, overlays and plots share one time axis."""

_STUDY_TESTS: list[tuple[Callable, Callable]] = []


def blueprint(*stages: str, when: Callable[[list[str]], bool] | None = None):
    """Register `fn(rrb, paths: list[str]) -> rrb.Blueprint` for logs made by any of
    `stages` (read from the logs' provenance), or, failing that, logs whose entity paths
    satisfy `when(paths)`. `paths` are the entity paths that hold data: the logs' topics (what
    Rerun's loader makes of them) and everything the renderers drew; a view is made only
    for paths in it, so no panel is empty."""

    def deco(fn: Callable) -> Callable:
        for s in stages:
            _BLUEPRINTS[s] = fn
        if when is not None:
            _STUDY_TESTS.append((when, fn))
        return fn

    return deco


def blueprint_for(stage: str | list[str] | None, paths: list[str] | None = None) -> Callable | None:
    """The blueprint of the first of `stage` that has one, else the first whose `when`
    accepts `paths`."""
    stages = [stage] if isinstance(stage, str) or stage is None else list(stage)
    for s in stages:
        if (fn := _BLUEPRINTS.get(s or "")) is not None:
            return fn
    for when, fn in _STUDY_TESTS:
        if paths is not None and when(paths):
            return fn
    return None


def load_renderers() -> dict[str, list[Renderer]]:
    """Import every module of cbtools.view so the domains' renderers register."""
    import cbtools.view as pkg

    for mod in pkgutil.iter_modules(pkg.__path__):
        if mod.name not in ("registry", "render", "browser", "check"):
            importlib.import_module(f"cbtools.view.{mod.name}")
    return _RENDERERS


def panels(rrb) -> list:
    """The side panels folded away and the time panel on the loader's timeline: a recording
    opens on its views."""
    return [rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(timeline=TIMELINE, state="collapsed")]


def has(paths: list[str], prefix: str) -> bool:
    """Whether `prefix` or anything under it holds data."""
    prefix = prefix.rstrip("/") or "/"
    return any(p == prefix or p.startswith(prefix + "/") or prefix == "/" for p in paths)


_STATE: list = []


def state(obj):
    """Register a renderer module's mutable state (a dict or set): emptied before each
    recording, so nothing of one recording leaks into the next."""
    _STATE.append(obj)
    return obj


def reset_state() -> None:
    for obj in _STATE:
        obj.clear()
