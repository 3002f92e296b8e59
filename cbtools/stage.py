"""Stages: registration, the context a stage runs in, and `run_stage`, the one way to run one.

A stage is a function `(ctx: StageContext, cfg: Config) -> dict` registered with `@stage`.
Its config is a dataclass whose field names are the CLI flags and the pipeline keys; the
returned dict holds the headline figures the pipeline summary prints. The CLI and the
pipeline runner both call `run_stage`, which checks the inputs and the output path before any
work starts, so a bad path never costs a long computation or leaves a partial file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cbtools.errors import BadInput
from cbtools.log.chunks import check_mcap_file
from cbtools.log.writer import LogWriter, Provenance, rfc3339_now
from cbtools.params import check_config, check_params, secret_fields
from cbtools.pipeline.executors import placement


@dataclass(frozen=True)
class StageSpec:
    name: str
    config: type
    fn: Callable[..., dict]
    version: str = "1"
    inputs: str = "mcap"
    """'mcap' (inputs are logs, validated), 'any' (files of other kinds), or 'none'."""


_STAGES: dict[str, StageSpec] = {}


def stage(name: str, *, config: type, version: str = "1", inputs: str = "mcap"):
    """Register `fn(ctx, cfg) -> dict` as the stage `name`."""
    if not dataclasses.is_dataclass(config):
        raise TypeError(f"stage {name}: config must be a dataclass")

    def deco(fn):
        _STAGES[name] = StageSpec(name, config, fn, version, inputs)
        return fn

    return deco


def discover() -> None:
    """Import every `stages` module under `cbtools` (a domain's, or a method subpackage's:
    `cbtools/<study>/<method>/stages.py`) so their stages register.

    Found by walking the source folders, so no package is imported just to be searched.
    """
    import cbtools

    root = Path(cbtools.__file__).parent
    for path in sorted(root.rglob("stages.py")):
        parts = path.relative_to(root).with_suffix("").parts
        if all((root.joinpath(*parts[:i]) / "__init__.py").exists() for i in range(1, len(parts))):
            importlib.import_module(".".join(("cbtools",) + parts))


def get_stage(name: str) -> StageSpec:
    if name not in _STAGES:
        discover()
    if name not in _STAGES:
        raise BadInput(f"unknown stage '{name}'; known stages: {', '.join(sorted(_STAGES))}")
    return _STAGES[name]


def all_stages() -> dict[str, StageSpec]:
    discover()
    return dict(_STAGES)


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def make_config(spec: StageSpec, params: dict[str, Any]):
    """params (CLI flags or pipeline keys) -> the stage's config; BadInput names a bad key."""
    names = {f.name for f in dataclasses.fields(spec.config)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise BadInput(f"stage {spec.name}: unknown parameter(s) {', '.join(unknown)}; "
                       f"it takes: {', '.join(sorted(names)) or 'none'}")
    try:
        cfg = spec.config(**check_params(spec.config, params))
        check_config(cfg)
        return cfg
    except BadInput as exc:
        raise BadInput(f"stage {spec.name}: {exc}") from None
    except (ValueError, TypeError) as exc:
        raise BadInput(f"stage {spec.name}: {exc}") from None


def config_dict(cfg) -> dict:
    """The config as stored in provenance and cache keys; secret fields are '***'."""
    secret = secret_fields(type(cfg))
    redact = getattr(cfg, "redacted", None)
    out = {}
    for k, v in dataclasses.asdict(cfg).items():
        if k in secret:
            v = "***" if v else v
        out[k] = str(v) if isinstance(v, Path) else v
    return redact(out) if callable(redact) else out


@dataclass
class StageContext:
    """What a running stage sees: its inputs, its output, seed, and helpers."""

    spec: StageSpec
    inputs: list[Path]
    output: Path
    config: Any
    seed: int | None = None
    quiet: bool = True
    force: bool = False
    input_hashes: list[str] = field(default_factory=list)
    start_time: str = ""
    writers: list[LogWriter] = field(default_factory=list, repr=False)
    """Every writer `writer()` handed out: `run_stage` aborts them if the stage fails."""

    def provenance(self) -> Provenance:
        return Provenance(stage=self.spec.name, params=config_dict(self.config),
                          inputs=[{"path": str(p), "sha256": h}
                                  for p, h in zip(self.inputs, self.input_hashes)],
                          seed=self.seed, version=version_string(self.spec),
                          start_time=self.start_time)

    def writer(self, **kwargs) -> LogWriter:
        """The stage's output log, with provenance; written atomically."""
        w = LogWriter(self.output, provenance=self.provenance(), force=self.force, **kwargs)
        self.writers.append(w)
        return w

    def progress(self, iterable: Iterable, total: int | None = None, description: str = "", *,
                 unit: str = "", postfix: Callable[[], Any] | None = None) -> Iterable:
        """`iterable` with its progress on stderr, named '<stage>: <description>' (or the plural
        `unit`): a live bar with a rate-based ETA on a terminal, else a plain line at most every
        30 s ($CBTOOLS_PROGRESS_S) and, after one, a last at the end; silent with --quiet.
        `postfix` (a callable returning a dict such as {"loss": 0.12}, read as each line is
        drawn) or the returned iterable's `set_postfix(loss=...)` adds the figures of the
        moment. See cbtools/pipeline/progress.py."""
        from cbtools.pipeline.progress import track

        return track(iterable, self.spec.name, description, total, unit=unit, quiet=self.quiet,
                     postfix=postfix)


def version_string(spec: StageSpec) -> str:
    from cbtools import __version__

    return f"{__version__}+{spec.name}.{spec.version}"


def check_output(output: Path, inputs: Sequence[Path], force: bool) -> None:
    """The output may not be an input, exist (without force), be anything but a regular file
    (a directory, device, FIFO, socket or symbolic link: refused even with force), or sit
    in a missing or unwritable directory."""
    from cbtools.log.atomic import check_target

    output = Path(output)
    out = output.resolve()
    for p in inputs:
        p = Path(p)
        if p.exists() and p.resolve() == out:
            raise BadInput(f"{output}: output path is also an input; choose another -o")
    check_target(output, force)
    parent = output.parent if str(output.parent) else Path(".")
    if not parent.is_dir():
        raise BadInput(f"{output}: output directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise BadInput(f"{output}: output directory {parent} is not writable")


def check_seed(seed) -> None:
    """A seed is a non-negative integer (numpy's generators refuse anything else)."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise BadInput(f"--seed {seed!r}: expected a non-negative integer")


def run_stage(name: str, inputs: Sequence[str | Path], output: str | Path,
              params: dict[str, Any] | None = None, *, force: bool = False,
              seed: int | None = None, quiet: bool = True) -> dict:
    """Validate, then run the stage; returns its headline figures."""
    spec = get_stage(name)
    cfg = make_config(spec, dict(params or {}))
    paths = [Path(p) for p in inputs]
    output = Path(output)
    for p in paths:
        if spec.inputs == "mcap":
            check_mcap_file(p)
        elif not p.exists():
            raise BadInput(f"{p}: no such file or directory")
    check_seed(seed)
    check_output(output, paths, force)
    hashes = [sha256_file(p) if p.is_file() else "" for p in paths]
    ctx = StageContext(spec, paths, output, cfg, seed=seed, quiet=quiet, force=force,
                       input_hashes=hashes, start_time=rfc3339_now())
    try:
        with placement(cfg, stage=name, seed=seed, quiet=quiet):   # where its shards run
            result = spec.fn(ctx, cfg) or {}
    except BaseException:
        for w in ctx.writers:  # only this run's own temporary files; nothing else is touched
            w.abort()
        raise
    if not output.exists():
        raise RuntimeError(f"stage {name} returned without writing {output}")
    return result
