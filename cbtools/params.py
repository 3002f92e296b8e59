"""Stage parameters: declared once, on the config dataclass, and checked in one place.

A stage's config is a dataclass. Each field is a parameter: its name is the pipeline key and
(with `_` as `-`) the CLI flag, its annotation the type, its default the default, and its
attribute docstring (or `param(help=...)`) the help text. `param()` adds what a plain field
cannot say: a short flag, a range, the allowed choices.

    @dataclass(frozen=True)
    class AlignConfig:
        n: int = param(1500, help="Points per aligned demonstration.", min=2)

`check_params(spec_name, config_cls, params)` turns user-given values (TOML from a pipeline
file or `--set`, or what Typer parsed from flags) into checked values: the right type (an int
where an int is declared, a list where a list is, never a string read letter by letter),
finite floats, inside the declared range. Every refusal is one sentence naming the field.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import MISSING
from typing import Any

from cbtools.errors import BadInput

META_KEY = "cbtools"


@dataclasses.dataclass(frozen=True)
class ParamMeta:
    help: str = ""
    short: str | None = None
    """A short flag such as '-n' (the long flag is always the field name with dashes)."""
    flag: str | None = None
    """The long flag when it is not the field name with dashes (e.g. '--n')."""
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    choices: tuple | None = None
    finite: bool = True
    """Floats must be finite (NaN and inf are refused) unless False."""
    secret: bool = False
    """Never printed and never written into a log's provenance (shown as '***')."""
    cli: bool = True
    """False: a pipeline key only, no CLI flag."""


def param(default: Any = MISSING, *, help: str = "", short: str | None = None,
          flag: str | None = None, min: float | None = None, max: float | None = None,
          min_exclusive: bool = False, max_exclusive: bool = False,
          choices: tuple | list | None = None, finite: bool = True, secret: bool = False,
          cli: bool = True, default_factory: Any = MISSING) -> Any:
    """A config field with its CLI and validation metadata."""
    meta = ParamMeta(help, short, flag, min, max, min_exclusive, max_exclusive,
                     tuple(choices) if choices is not None else None, finite, secret, cli)
    if default_factory is not MISSING:
        return dataclasses.field(default_factory=default_factory, metadata={META_KEY: meta})
    return dataclasses.field(default=default, metadata={META_KEY: meta})


def meta_of(f: dataclasses.Field) -> ParamMeta:
    return f.metadata.get(META_KEY) or ParamMeta()


def type_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


# ---------------------------------------------------------------------------- checking

def _is_optional(hint) -> tuple[bool, Any]:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) != len(typing.get_args(hint)):
            # a union of the hint's remaining args, built at runtime: there is no `X | Y` to write
            return True, args[0] if len(args) == 1 else typing.Union[tuple(args)]  # noqa: UP007
    return False, hint


def _describe(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


_KIND = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}


def _scalar(field: str, hint, value):
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise BadInput(f"{field}: expected true or false, got {_describe(value)}")
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BadInput(f"{field}: expected an integer, got {_describe(value)}")
        if isinstance(value, float):
            if not (math.isfinite(value) and value.is_integer()):
                raise BadInput(f"{field}: expected an integer, got {value!r}")
            value = int(value)
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BadInput(f"{field}: expected a number, got {_describe(value)}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise BadInput(f"{field}: expected a string, got {_describe(value)}")
        return value
    return value  # Path and other types: the config's own __post_init__ checks them


def coerce(field: str, hint, value):
    """value -> the declared type (lists for sequences); BadInput naming `field` otherwise."""
    optional, inner = _is_optional(hint)
    if value is None:
        if optional:
            return None
        raise BadInput(f"{field}: a value is required")
    hint = inner
    origin = typing.get_origin(hint)
    if origin in (list, tuple):
        args = typing.get_args(hint)
        if isinstance(value, str):
            if origin is tuple and args and all(a in (int, float) for a in args if a is not ...):
                return value  # "x,y,z": the config parses it (and its length)
            raise BadInput(f"{field}: expected a list, got the string {value!r} "
                           f"(write [{value!r}] for one element)")
        if not isinstance(value, (list, tuple)):
            raise BadInput(f"{field}: expected a list, got {_describe(value)}")
        if origin is tuple and args and args[-1] is not ...:
            if len(value) != len(args):
                raise BadInput(f"{field}: expected {len(args)} values, got {len(value)}")
            items = [coerce(f"{field}[{i}]", a, v) for i, (a, v) in enumerate(zip(args, value))]
        else:
            elem = args[0] if args else Any
            items = [coerce(f"{field}[{i}]", elem, v) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    return _scalar(field, hint, value)


def _walk_floats(value):
    if isinstance(value, float):
        yield value
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _walk_floats(v)


def range_text(lo: float | None = None, hi: float | None = None, lo_open: bool = False,
               hi_open: bool = False, integer: bool = False) -> str:
    """How an allowed range reads in a message: 'a finite number in [0, 1)', 'an integer >= 1'."""
    kind = "an integer" if integer else "a finite number"
    if lo is not None and hi is not None:
        return f"{kind} in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{kind} {'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{kind} {'<' if hi_open else '<='} {hi:g}"
    return kind


def check_range(field: str, meta: ParamMeta, value) -> None:
    """Finite floats, min/max and choices from the field's metadata."""
    if value is None:
        return
    if meta.finite:
        for v in _walk_floats(value):
            if not math.isfinite(v):
                raise BadInput(f"{field}: expected a finite number, got {v!r}")
    if meta.choices is not None and value not in meta.choices:
        raise BadInput(f"{field}: expected one of {', '.join(map(str, meta.choices))}, "
                       f"got {value!r}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        lo, hi = meta.min, meta.max
        if lo is not None and (value < lo or (meta.min_exclusive and value == lo)):
            rel = ">" if meta.min_exclusive else ">="
            raise BadInput(f"{field}: expected a value {rel} {lo:g}, got {value!r}")
        if hi is not None and (value > hi or (meta.max_exclusive and value == hi)):
            rel = "<" if meta.max_exclusive else "<="
            raise BadInput(f"{field}: expected a value {rel} {hi:g}, got {value!r}")


def check_params(config_cls: type, params: dict[str, Any]) -> dict[str, Any]:
    """Typed and range-checked params (before the config's own __post_init__ runs)."""
    hints = type_hints(config_cls)
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    out = {}
    for name, value in params.items():
        f = fields[name]
        value = coerce(name, hints[name], value)
        check_range(name, meta_of(f), value)
        out[name] = value
    return out


def check_config(cfg) -> None:
    """After __post_init__: every float field (also inside tuples) is finite unless allowed."""
    for f in dataclasses.fields(cfg):
        check_range(f.name, meta_of(f), getattr(cfg, f.name))


def secret_fields(config_cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(config_cls) if meta_of(f).secret}
