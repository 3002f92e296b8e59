"""Stage commands derived from their config dataclasses: parameters are declared once.

A stage command is its positional inputs, `-o/--output`, `--force`, `--quiet`, `--seed` where
chance enters, and one option per config field. Each option's flag, type, default and help
come from the field (see `cbtools.params`): the name (`pos_tol_mm` -> `--pos-tol-mm`), the
annotation, the default, and `param(help=..., short=..., flag=...)` or else the field's
attribute docstring. So `cbtools stages`, `--help` and the pipeline keys cannot disagree.

    def register(app):
        stage_command(app, "align", AlignConfig, "Align demonstrations: RDP, resample, DTW.",
                      inputs=Args.many("inputs", "Demonstration logs."))

Nothing heavy is imported here, and config classes live in light modules
(`cbtools/<domain>/config.py`), so `cbtools --help` stays instant.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import sys
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import typer

from cbtools.params import _is_optional, meta_of, type_hints


@dataclass(frozen=True)
class Arg:
    """A positional argument of a stage command."""

    name: str
    help: str
    many: bool = False
    optional: bool = False


class Args:
    @staticmethod
    def one(name: str, help: str) -> tuple[Arg, ...]:
        return (Arg(name, help),)

    @staticmethod
    def many(name: str, help: str) -> tuple[Arg, ...]:
        return (Arg(name, help, many=True),)

    none: tuple[Arg, ...] = ()


@cache
def _module_classes(filename: str) -> dict[str, ast.ClassDef]:
    """Top-level classes of a source file, parsed once (inspect.getsource is much slower)."""
    try:
        tree = ast.parse(Path(filename).read_text())
    except (OSError, SyntaxError, ValueError):
        return {}
    return {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}


@cache
def field_docs(cls: type) -> dict[str, str]:
    """Attribute docstrings of a dataclass (the string literal under each field)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        module = sys.modules.get(klass.__module__)
        node = _module_classes(getattr(module, "__file__", "") or "").get(klass.__name__)
        body = node.body if node is not None else []
        for prev, item in itertools.pairwise(body):
            if (isinstance(prev, ast.AnnAssign) and isinstance(prev.target, ast.Name)
                    and isinstance(item, ast.Expr) and isinstance(item.value, ast.Constant)
                    and isinstance(item.value.value, str)):
                docs[prev.target.id] = " ".join(item.value.value.split())
    return docs


def _cli_default(value: Any) -> Any:
    """A config default as the flag shows it: tuples of numbers as 'x,y,z'."""
    if isinstance(value, tuple) and value and all(isinstance(v, (int, float)) for v in value):
        return ",".join(f"{v:g}" for v in value)
    return value


def _cli_type(hint) -> Any:
    """The annotation Typer sees for a config field's type."""
    optional, inner = _is_optional(hint)
    origin = typing.get_origin(inner)
    if origin in (list, tuple):
        args = [a for a in typing.get_args(inner) if a is not ...]
        if args and all(a in (int, float) for a in args):
            return str | None  # "x,y,z"
        return list[str] | None
    if optional:
        return inner | None
    return inner


@dataclass(frozen=True)
class Option:
    """One derived option: the keyword the command function takes and its Typer parameter."""

    name: str
    annotation: Any
    info: Any
    field: str | None
    unset_is_default: bool = False
    """None from Typer means 'not given': the config's default applies (repeatable flags)."""


def config_options(config: type, *, exclude: Sequence[str] = (),
                   overrides: dict[str, dict] | None = None) -> list[Option]:
    """One Typer option per config field (fields in `exclude` left out)."""
    hints = type_hints(config)
    docs = field_docs(config)
    overrides = overrides or {}
    out = []
    for f in dataclasses.fields(config):
        meta = meta_of(f)
        if f.name in exclude or not meta.cli:
            continue
        if f.default is not dataclasses.MISSING:
            default = _cli_default(f.default)
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            default = _cli_default(f.default_factory())  # type: ignore[misc]
        else:
            default = ...
        annotation = _cli_type(hints[f.name])
        unset_is_default = False
        if typing.get_origin(annotation) in (typing.Union, types.UnionType) and default == ():
            default, unset_is_default = None, True
        decls = []  # Typer's own: --pos-tol-mm, and --x/--no-x for booleans
        if meta.flag or meta.short:
            long = meta.flag or "--" + f.name.replace("_", "-")
            if hints[f.name] is bool and "/" not in long:
                long = f"{long}/--no-{long[2:]}"
            decls = [long] + ([meta.short] if meta.short else [])
        kw = dict(help=meta.help or docs.get(f.name, ""))
        kw.update(overrides.get(f.name, {}))
        decls = kw.pop("decls", decls)
        out.append(Option(f.name, annotation, typer.Option(default, *decls, **kw), f.name,
                          unset_is_default))
    return out


def _params_from(kwargs: dict, options: list[Option]) -> dict:
    params = {}
    for opt in options:
        if opt.field is None:
            continue
        value = kwargs[opt.name]
        if value is None and opt.unset_is_default:
            continue  # a repeatable flag not given: the config's own default (e.g. ())
        if isinstance(value, list):
            value = tuple(value)
        params[opt.field] = value
    return params


def stage_command(app: typer.Typer, stage: str, config: type, doc: str, *,
                  name: str | None = None, inputs: Sequence[Arg] = (), seed: bool = False,
                  exclude: Sequence[str] = (), overrides: dict[str, dict] | None = None,
                  extra: Sequence[Option] = (),
                  prepare: Callable[[dict, list[Path], dict], list[Path]] | None = None,
                  after: Callable[[dict, dict], None] | None = None,
                  output: str = "required",
                  run: Callable[[dict, list[Path], dict], None] | None = None) -> Callable:
    """Register the command for `stage` on `app`, its options derived from `config`.

    `config` is the stage's config class (from a light module: building the app must not
    import the stage's heavy dependencies; tests check it is the class the stage runs with).
    `doc` is the command's help. `extra`: options that are not config fields (their values reach `prepare`);
    `prepare(kwargs, inputs, params) -> inputs`: adjust inputs/params before the run;
    `after(figures, kwargs)`: print what the command reports;
    `output="optional"` with `run(kwargs, inputs, params)`: a command that reports on its
    inputs and writes the stage's log only when `-o` is given (`run` does both).
    """
    options = config_options(config, exclude=exclude, overrides=overrides) + list(extra)

    parameters = []
    for arg in inputs:
        if arg.many:
            ann, default = list[Path], typer.Argument(..., help=arg.help)
        elif arg.optional:
            ann, default = Path | None, typer.Argument(None, help=arg.help)
        else:
            ann, default = Path, typer.Argument(..., help=arg.help)
        parameters.append((arg.name, ann, default))
    if output == "required":
        parameters.append(("output", Path, typer.Option(..., "-o", "--output",
                                                        help="Output MCAP log.")))
    else:
        parameters.append(("output", Path | None, typer.Option(
            None, "-o", "--output", help="Also write the result to this MCAP log.")))
    parameters += [(o.name, o.annotation, o.info) for o in options]
    if seed:
        parameters.append(("seed", int, typer.Option(0, "--seed", help="Seed of every random "
                                                     "choice: same seed, same log.")))
    parameters.append(("force", bool, typer.Option(False, "--force",
                                                   help="Overwrite an existing output.")))
    parameters.append(("quiet", bool, typer.Option(False, "--quiet", "-q",
                                                   help="No progress bar.")))

    def command(**kwargs):
        from cbtools.cli_util import invoke

        paths: list[Path] = []
        for arg in inputs:
            value = kwargs[arg.name]
            if value is None:
                continue
            paths += list(value) if arg.many else [value]
        params = _params_from(kwargs, options)
        if prepare is not None:
            paths = prepare(kwargs, paths, params)
        if run is not None:
            run(kwargs, paths, params)
            return
        figures = invoke(stage, paths, kwargs["output"], params, force=kwargs["force"],
                         seed=kwargs.get("seed"), quiet=kwargs["quiet"])
        if after is not None:
            after(figures, kwargs)

    command.__signature__ = inspect.Signature([
        inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=d, annotation=a)
        for n, a, d in parameters])
    command.__annotations__ = {n: a for n, a, _ in parameters}
    command.__doc__ = doc
    command.stage, command.config = stage, config
    command.__name__ = (name or stage).replace("-", "_") + "_cmd"
    app.command(name or stage)(command)
    return command
