"""The local executor: run stages in order, cache on (stage version, params, seed, input hashes)."""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from cbtools.errors import CbtoolsError
from cbtools.pipeline.spec import Pipeline, StageEntry, load_pipeline


@dataclass
class StageRun:
    name: str
    command: str
    output: Path
    status: str
    seconds: float
    figures: dict = field(default_factory=dict)


def resolve_inputs(pipeline: Pipeline, entry: StageEntry, outputs: dict[str, Path]) -> list[Path]:
    base = pipeline.path.parent
    paths = []
    for ref in entry.inputs:
        if ref.startswith("@"):
            paths.append(outputs[ref[1:]])
        else:
            p = Path(ref)
            paths.append(p if p.is_absolute() else (base / p))
    return paths


def cache_key(entry: StageEntry, inputs: list[Path]) -> str:
    from cbtools.stage import config_dict, get_stage, make_config, sha256_file, version_string

    spec = get_stage(entry.command)
    cfg = make_config(spec, entry.params)
    blob = json.dumps({
        "stage": entry.command, "version": version_string(spec), "params": config_dict(cfg),
        "seed": entry.seed,
        "inputs": [sha256_file(p) if p.is_file() else str(p) for p in inputs],
    }, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def run_pipeline(pipeline: Pipeline, out: Path, *, force: bool = False,
                 quiet: bool = False) -> list[StageRun]:
    from cbtools.stage import run_stage, sha256_file

    out.mkdir(parents=True, exist_ok=True)
    cache_dir = out / ".cache"
    cache_dir.mkdir(exist_ok=True)
    outputs: dict[str, Path] = {}
    runs: list[StageRun] = []
    for entry in pipeline.stages:
        output = out / entry.output_name
        outputs[entry.name] = output
        inputs = resolve_inputs(pipeline, entry, outputs)
        try:
            key = cache_key(entry, inputs)
        except CbtoolsError as exc:
            raise type(exc)(f"stage '{entry.name}' ({entry.command}): {exc}") from None
        record_path = cache_dir / f"{entry.name}.json"
        record = json.loads(record_path.read_text()) if record_path.is_file() else {}
        if (not force and record.get("key") == key and output.is_file()
                and record.get("output_sha256") == sha256_file(output)):
            runs.append(StageRun(entry.name, entry.command, output, "cached", 0.0,
                                 record.get("figures", {})))
            continue
        t0 = time.perf_counter()
        try:
            figures = run_stage(entry.command, inputs, output, entry.params, force=True,
                                seed=entry.seed, quiet=quiet)
        except CbtoolsError as exc:
            raise type(exc)(f"stage '{entry.name}' ({entry.command}): {exc}") from None
        seconds = time.perf_counter() - t0
        record_path.write_text(json.dumps({"key": key, "output_sha256": sha256_file(output),
                                           "figures": figures}, default=str, indent=1))
        runs.append(StageRun(entry.name, entry.command, output, "ran", seconds, figures))
    return runs


def run_file(path: Path, out: Path, *, force: bool = False, overrides=(), quiet: bool = False):
    return run_pipeline(load_pipeline(path, list(overrides)), out, force=force, quiet=quiet)


def print_summary(runs: list[StageRun]) -> None:
    """One row per stage with its headline figures; reports (long text) printed after."""
    from rich.console import Console
    from rich.table import Table

    console = Console()
    if not console.is_terminal:
        console = Console(width=160)
    table = Table("stage", "command", "status", "seconds", "figures", title="pipeline summary")
    reports = []
    for r in runs:
        figs = {k: v for k, v in r.figures.items() if k != "report"}
        text = ", ".join(f"{k}={_fmt(v)}" for k, v in figs.items())
        table.add_row(r.name, r.command, r.status, f"{r.seconds:.1f}", text)
        if "report" in r.figures:
            reports.append((r.name, r.figures["report"]))
    console.print(table)
    for name, report in reports:
        console.print(f"\n[bold]{name}[/]")
        console.print(report, markup=False, highlight=False)


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)
