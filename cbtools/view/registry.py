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
from typing import Callable

Renderer = Callable[..., None]
_RENDERERS: dict[str, list[Renderer]] = {}
_BLUEPRINTS: dict[str, Callable] = {}
_FINISHERS: dict[str, list[Callable]] = {}


def renderer(schema: str, topics: str | list[str] | None = None):
    """Register `fn(rr, entity: str, msg, log_time_ns: int)` for messages of `schema`,
    optionally only on topics matching a glob (or any of several): a standard type's
    renderer then does not make every log's messages of that type decode in Python."""
    from cbtools.log.schema import full_name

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
    from cbtools.log.schema import full_name

    def deco(fn: Callable) -> Callable:
        _FINISHERS.setdefault(full_name(schema), []).append(fn)
        return fn

    return deco


def finishers_for(schema: str) -> list[Callable]:
    return _FINISHERS.get(schema, [])


def blueprint(stage: str):
    """Register `fn(rrb, topics: list[str]) -> rrb.Blueprint` for logs made by `stage`
    (read from the log's provenance record)."""

    def deco(fn: Callable) -> Callable:
        _BLUEPRINTS[stage] = fn
        return fn

    return deco


def blueprint_for(stage: str | None) -> Callable | None:
    return _BLUEPRINTS.get(stage or "")


def load_renderers() -> dict[str, list[Renderer]]:
    """Import every module of cbtools.view so the domains' renderers register."""
    import cbtools.view as pkg

    for mod in pkgutil.iter_modules(pkg.__path__):
        if mod.name not in ("registry", "render"):
            importlib.import_module(f"cbtools.view.{mod.name}")
    return _RENDERERS
