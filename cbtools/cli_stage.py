"""Stage commands derived from their config dataclasses: parameters are declared once.

A stage command is its positional inputs, `-o/--output`, the switches `--force/--no-force` and
`--quiet/--no-quiet`, `--seed` where chance enters, and one option per config field. Each
option's flag, type, default and help come from the field (see `cbtools.params`): the name
(`pos_tol_mm` -> `--pos-tol-mm`), the annotation, the default, and `param(help=..., short=...,
flag=...)` or else the field's attribute docstring. So `cbtools stages`, `--help` and the pipeline keys cannot disagree.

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
from typer._click.exceptions import UsageError  # Typer's own click (no public alias)
from typer.core import TyperArgument, TyperCommand, TyperGroup, TyperOption

from cbtools.params import _is_optional, meta_of, type_hints

PANELS = {"pose": "Pose (Ch. 2)", "lfd": "LfD (Ch. 3)", "ctrl": "CTRL (Ch. 3)",
          "twin": "Twin (Ch. 4)"}
"""The `cbtools --help` panel of a stage command, by its config's domain (cbtools.<domain>.*)."""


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
        if meta.choices:
            kw["metavar"] = "[" + "|".join(map(str, meta.choices)) + "]"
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
    parameters.append(("force", bool, typer.Option(False, "--force/--no-force", show_default=False,
                                                   help="Overwrite an existing output.")))
    parameters.append(("quiet", bool, typer.Option(False, "--quiet/--no-quiet", "-q",
                                                   show_default=False, help="No progress bar.")))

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
    app.command(name or stage, cls=CbCommand, rich_help_panel=panel_of(config))(command)
    return command


def panel_of(config: type) -> str | None:
    """The help panel of the commands of a config class's domain (None: Typer's default)."""
    parts = config.__module__.split(".")
    return PANELS.get(parts[1]) if len(parts) > 1 and parts[0] == "cbtools" else None


# --- How help reads: one convention for every command -------------------------------------
# Typer builds its click parameters itself (no class to pass), so `polish` adjusts them once
# the tree is built: CbGroup (the app's group class) runs it over every command below it.

_TYPE_NAMES = {int: "INTEGER", float: "FLOAT", str: "TEXT", bool: "BOOLEAN"}
_BOOL_WORDS = {"true", "false", "yes", "no", "on", "off", "1", "0"}
"""Words that, after a switch, mean the user took it for an option with a value."""


def _type_name(param) -> str:
    """click's name for a parameter's type: PATH, INTEGER, FLOAT, TEXT (a list: its item's)."""
    desc = param.type_descriptor
    if desc.is_path:
        return "PATH"
    annotation = desc.annotation
    if typing.get_origin(annotation) in (list, tuple):
        args = [a for a in typing.get_args(annotation) if a is not ...]
        annotation = args[0] if len(set(args)) == 1 else annotation
        if annotation is Path:
            return "PATH"
    if desc.is_choice:
        return "[" + "|".join(str(getattr(c, "value", c)) for c in desc.choices or ()) + "]"
    return _TYPE_NAMES.get(annotation, getattr(annotation, "__name__", "TEXT").upper())


class CbArgument(TyperArgument):
    """A positional argument shown the click way: `INPUTS...` and `[LOG]`, not `{inputs}...`."""

    __slots__ = ()  # no state of its own: `polish` may give a built one this class

    def _usage_display_name(self) -> str:  # the metavar: "INPUTS..." (see `polish`)
        return self.display_name_raw if self.required else f"[{self.display_name_raw}]"

    def display_type_rich(self, ctx) -> str | None:
        return _type_name(self)


def _escape(text: str | None) -> str | None:
    """Help text shown as written: `[x, y, z]` is text, not Rich markup to be swallowed."""
    if not text:
        return text
    from rich.markup import escape

    return escape(text)


def polish(cmd) -> None:
    """Help text escaped; arguments in CAPS; option types as click names them (FLOAT, PATH);
    switches without a type (`--force`, not `--force <bool>`, which reads as taking a value).
    Idempotent; recurses into groups."""
    if getattr(cmd, "_cbtools_polished", False):
        return
    cmd._cbtools_polished = True
    if type(cmd) is TyperCommand:  # the same command and state; only its help and errors differ
        cmd.__class__ = CbCommand
    elif type(cmd) is TyperGroup:
        cmd.__class__ = CbGroup
    cmd.help = _escape(cmd.help)
    cmd.short_help = _escape(cmd.short_help)
    for p in cmd.params:
        p.help = _escape(getattr(p, "help", None))
        if type(p) is TyperArgument:
            p.__class__ = CbArgument
            if p.metavar is None:
                p.metavar = p.name.upper() + ("..." if p.nargs != 1 else "")
        elif isinstance(p, TyperOption) and p.metavar is None:
            p.metavar = "" if p.is_flag or p.count else _type_name(p)
    for sub in getattr(cmd, "commands", {}).values():
        polish(sub)


def _switch_help(opt):
    if opt is not None and opt.metavar is None:
        opt.metavar = ""  # `-h, --help`, a switch like the others
    return opt


class CbCommand(TyperCommand):
    """A command whose switches refuse a value in words: `--force true` is a usage error
    saying so (not 'unexpected extra argument', nor an input file named 'true').
    Every command of the app is one (`polish` makes Typer's plain ones so)."""

    __slots__ = ()  # no state of its own: `polish` may give a built one this class

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        polish(self)

    def get_help_option(self, ctx):
        return _switch_help(super().get_help_option(ctx))

    def parse_args(self, ctx, args: list[str]) -> list[str]:
        switches = {o: p for p in self.params if isinstance(p, TyperOption) and p.is_flag
                    and not p.count for o in (*p.opts, *p.secondary_opts)}
        for opt, word in itertools.pairwise(args):
            if opt == "--":
                break
            p = switches.get(opt)
            if p is not None and word.lower() in _BOOL_WORDS and not Path(word).exists():
                other = p.secondary_opts if opt in p.opts else p.opts
                instead = f"{opt} (or {other[0]})" if other else opt
                raise UsageError(f"{opt} is a switch and takes no value: write {instead}, "
                                 f"not '{opt} {word}'.", ctx=ctx)
        return super().parse_args(ctx, args)


class CbGroup(TyperGroup):
    """The app's group: every command below it reads the same way (see `polish`)."""

    __slots__ = ()  # no state of its own: `polish` may give a built one this class

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        polish(self)

    def get_help_option(self, ctx):
        return _switch_help(super().get_help_option(ctx))
