"""Run a pipeline: stages in order (or concurrently on Ray), cached on (stage version, params,
seed, input hashes); placement fields (executor, ray_address) are not part of the key."""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from cbtools.errors import BadInput, CbtoolsError
from cbtools.pipeline.spec import Pipeline, StageEntry, load_pipeline


@dataclass
class StageRun:
    name: str
    command: str
    output: Path
    status: str
    seconds: float
    figures: dict = field(default_factory=dict)
    started: float = 0.0
    """Wall-clock start and end (time.time(), s) of a stage that ran."""
    ended: float = 0.0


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


def prepare_out(out: Path) -> Path:
    """--out as a directory (created if missing) with its `.cache` folder; BadInput if not."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out {out}: is a file, expected a directory for the stage outputs")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"--out {out}: cannot create the directory ({exc.strerror})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise BadInput(f"--out {out}: the directory is not writable")
    cache_dir = out / ".cache"
    if cache_dir.is_symlink() or (cache_dir.exists() and not cache_dir.is_dir()):
        raise BadInput(f"--out {out}: {cache_dir} is not a directory; the runner keeps its "
                       "records there, so move it away")
    try:
        cache_dir.mkdir(exist_ok=True)
    except OSError as exc:
        raise BadInput(f"--out {out}: cannot create {cache_dir} ({exc.strerror})") from None
    return cache_dir


def read_record(record_path: Path) -> dict:
    """The runner's record of a stage's last run, or {} when missing, unreadable or corrupt."""
    try:
        if record_path.is_symlink() or not record_path.is_file():
            return {}
        record = json.loads(record_path.read_bytes())
    except (OSError, ValueError, RecursionError):
        return {}
    if not isinstance(record, dict):
        return {}
    if not isinstance(record.get("key"), str) or not isinstance(record.get("output_sha256"), str):
        return {}
    if not isinstance(record.get("figures", {}), dict):
        record["figures"] = {}
    return record


def write_record(record_path: Path, record: dict) -> None:
    """Atomically: its own temporary file, then renamed over the old record."""
    from cbtools.log.atomic import write_bytes

    write_bytes(record_path, json.dumps(record, default=str, indent=1).encode(), force=True)


def output_is_ours(output: Path, record: dict) -> bool:
    """Whether `output` is the very file this runner wrote last time (same sha256)."""
    from cbtools.stage import sha256_file

    if output.is_symlink() or not output.is_file() or not record.get("output_sha256"):
        return False
    try:
        return sha256_file(output) == record["output_sha256"]
    except OSError:
        return False


def run_pipeline(pipeline: Pipeline, out: Path, *, force: bool = False,
                 quiet: bool = False, executor: str = "local", ray_address: str = "") -> list[StageRun]:
    """Run the stages into `out`: in order (local), or on Ray each stage as soon as the stages
    it reads have finished, independent ones at the same time (`executor="ray"`; its fan-out
    stages then put their shards on the cluster too). The same cache keys and records either way.

    A stage's output is replaced only when it is the file the runner itself wrote last
    time (its sha256 is in `.cache/<stage>.json`); any other file there is the user's and
    is kept unless `force` (`cbtools run --force`).
    """
    from cbtools.pipeline import executors
    from cbtools.stage import run_stage

    if executor not in executors.EXECUTORS:
        raise BadInput(f"--executor {executor!r}: expected one of {', '.join(executors.EXECUTORS)}")
    out = Path(out)
    cache_dir = prepare_out(out)
    if executor == "ray":
        return run_on_ray(pipeline, out, cache_dir, force=force, ray_address=ray_address, quiet=quiet)
    outputs: dict[str, Path] = {}
    runs: list[StageRun] = []
    lines = StageLines(len(pipeline.stages), quiet)
    for k, entry in enumerate(pipeline.stages):
        step = prepare_stage(pipeline, entry, out, cache_dir, outputs, force)
        if isinstance(step, StageRun):
            runs.append(step)
            lines.ended(k, step)
            continue
        lines.started(k, entry)
        started = time.time()
        try:
            figures = run_stage(entry.command, step.inputs, step.output, entry.params,
                                force=step.ours or force, seed=entry.seed, quiet=quiet)
        except CbtoolsError as exc:
            lines.failed(k, entry, time.time() - started)
            raise type(exc)(f"stage '{entry.name}' ({entry.command}): {exc}") from None
        runs.append(finish_stage(entry, step, figures, started, time.time()))
        lines.ended(k, runs[-1])
    return runs


class StageLines:
    """One line on stderr as each stage starts and one as it ends (or is found cached), with
    its seconds and headline figures: the same on a terminal and in a log file."""

    def __init__(self, n: int, quiet: bool = False, stream=None):
        self.n, self.quiet, self.stream = n, quiet, stream

    def _print(self, k: int, text: str) -> None:
        import sys

        if not self.quiet:
            print(f"[{k + 1}/{self.n}] {text}", file=self.stream or sys.stderr, flush=True)

    def started(self, k: int, entry: StageEntry) -> None:
        self._print(k, f"{entry.name} ({entry.command}) started")

    def failed(self, k: int, entry: StageEntry, seconds: float) -> None:
        from cbtools.pipeline.progress import fmt_duration

        self._print(k, f"{entry.name} ({entry.command}) failed after {fmt_duration(seconds)}")

    def ended(self, k: int, run: StageRun) -> None:
        from cbtools.pipeline.progress import fmt_duration

        what = "cached" if run.status == "cached" else f"done in {fmt_duration(run.seconds)}"
        figures = figures_text(run.figures)
        self._print(k, f"{run.name} ({run.command}) {what}" + (f": {figures}" if figures else ""))


def figures_text(figures: dict, limit: int = 300) -> str:
    """'k=v, k=v' of the headline figures (no report), one line of at most `limit` characters."""
    text = ", ".join(f"{k}={_fmt(v)}" for k, v in figures.items() if k != "report")
    if not text.isprintable():  # a name read from a log: escapes, never a newline or a terminal code
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return text if len(text) <= limit else text[:limit - 3] + "..."


@dataclass
class Step:
    """A stage that has to run: where, on what, and under which cache key."""

    output: Path
    inputs: list[Path]
    key: str
    record_path: Path
    ours: bool


def prepare_stage(pipeline: Pipeline, entry: StageEntry, out: Path, cache_dir: Path,
                  outputs: dict[str, Path], force: bool) -> Step | StageRun:
    """The cached StageRun when the stage's key is unchanged, else the Step to run (BadInput
    when its output is a file the runner did not write and not `force`)."""
    output = out / entry.output_name
    outputs[entry.name] = output
    inputs = resolve_inputs(pipeline, entry, outputs)
    try:
        key = cache_key(entry, inputs)
    except CbtoolsError as exc:
        raise type(exc)(f"stage '{entry.name}' ({entry.command}): {exc}") from None
    record_path = cache_dir / f"{entry.name}.json"
    record = read_record(record_path)
    ours = output_is_ours(output, record)
    if not force and ours and record["key"] == key:
        return StageRun(entry.name, entry.command, output, "cached", 0.0, record.get("figures", {}))
    if os.path.lexists(output) and not ours and not force:
        raise BadInput(f"stage '{entry.name}' ({entry.command}): {output} exists and is not "
                       "the output this runner wrote there last; pass --force to "
                       "overwrite it")
    return Step(output, inputs, key, record_path, ours)


def finish_stage(entry: StageEntry, step: Step, figures: dict, started: float, ended: float) -> StageRun:
    """Record the run (`.cache/<stage>.json`) and its row of the summary."""
    from cbtools.stage import sha256_file

    try:
        write_record(step.record_path, {"key": step.key, "output_sha256": sha256_file(step.output),
                                        "figures": figures})
    except CbtoolsError as exc:
        raise type(exc)(f"stage '{entry.name}' ({entry.command}): cannot record the run "
                        f"in {step.record_path}: {exc}") from None
    return StageRun(entry.name, entry.command, step.output, "ran", ended - started, figures, started, ended)


# -- concurrent stages on Ray ----------------------------------------------------------------
def run_on_ray(pipeline: Pipeline, out: Path, cache_dir: Path, *, force: bool = False,
               ray_address: str = "", quiet: bool = False) -> list[StageRun]:
    """Each stage a Ray task on this machine's node (stages read and write files in `out`),
    started when the stages it reads have finished; a fan-out stage's shards go anywhere in the
    cluster. The summary keeps the pipeline's order. A failing stage cancels the others."""
    from cbtools.pipeline import executors

    ray = executors.connect(ray_address)     # BadInput when Ray is missing
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    here = NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(), soft=False)
    task = ray.remote(num_cpus=1, max_retries=0)(_stage_task).options(scheduling_strategy=here)
    deps = {e.name: {r[1:] for r in e.inputs if r.startswith("@")} for e in pipeline.stages}
    outputs: dict[str, Path] = {}
    runs: dict[str, StageRun] = {}
    running: dict = {}      # ObjectRef -> (entry, step)
    lines = StageLines(len(pipeline.stages), quiet)
    index = {e.name: k for k, e in enumerate(pipeline.stages)}
    try:
        while len(runs) < len(pipeline.stages):
            busy = {e.name for e, _ in running.values()}
            for entry in pipeline.stages:
                if entry.name in runs or entry.name in busy or not deps[entry.name] <= set(runs):
                    continue
                step = prepare_stage(pipeline, entry, out, cache_dir, outputs, force)
                if isinstance(step, StageRun):
                    runs[entry.name] = step
                    lines.ended(index[entry.name], step)
                    continue
                lines.started(index[entry.name], entry)
                ref = task.remote(entry.command, step.inputs, step.output, _on_ray(entry),
                                  step.ours or force, entry.seed, os.getcwd())
                running[ref] = (entry, step)
            if not running:
                continue
            (ref,), _ = ray.wait(list(running), num_returns=1)
            entry, step = running.pop(ref)
            res = ray.get(ref)
            if "error" in res:
                exc = res["error"]
                lines.failed(index[entry.name], entry, res["ended"] - res["started"])
                raise type(exc)(f"stage '{entry.name}' ({entry.command}): {exc}")
            runs[entry.name] = finish_stage(entry, step, res["figures"], res["started"], res["ended"])
            lines.ended(index[entry.name], runs[entry.name])
    finally:  # a failure or Ctrl-C: the other stages stop and remove their temporary files
        for ref in running:
            ray.cancel(ref, force=False)
        if running:
            ray.wait(list(running), num_returns=len(running), timeout=30)
    return [runs[e.name] for e in pipeline.stages]


def _on_ray(entry: StageEntry) -> dict:
    """The stage's params with its shards on Ray too, where it fans out and says nothing else."""
    from dataclasses import fields

    from cbtools.stage import get_stage

    names = {f.name for f in fields(get_stage(entry.command).config)}
    if "executor" in names and "executor" not in entry.params:
        return {**entry.params, "executor": "ray"}
    return entry.params


def _stage_task(command: str, inputs: list, output: Path, params: dict, force: bool, seed,
                cwd: str) -> dict:
    """One stage in a Ray worker, in the driver's directory (the paths are the driver's); a
    CbtoolsError comes back as a value, re-raised by the driver."""
    from cbtools.stage import run_stage

    started, before = time.time(), os.getcwd()
    os.chdir(cwd)
    try:
        figures = run_stage(command, inputs, output, params, force=force, seed=seed, quiet=True)
    except CbtoolsError as exc:
        return {"error": exc, "started": started, "ended": time.time()}
    finally:
        os.chdir(before)
    return {"figures": figures, "started": started, "ended": time.time()}


def run_file(path: Path, out: Path, *, force: bool = False, overrides=(), quiet: bool = False,
             executor: str = "local", ray_address: str = ""):
    return run_pipeline(load_pipeline(path, list(overrides)), out, force=force, quiet=quiet,
                        executor=executor, ray_address=ray_address)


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
