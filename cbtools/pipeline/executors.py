"""Executors: where a fan-out stage's shards run (docs/scale_out.md).

A fan-out stage splits its work into shards, each a pure function of (the stage's config, its
seed, the shard index). `Executor.map(fn, shards, shared=(...))` calls `fn((shard, *shared))`
(`fn(shard)` without `shared`: the one-argument form of a process pool) for every shard and
yields the results in shard order, whatever ran them and in whatever order
they finished, so the driver writes the same messages on any executor and worker count.

* `local`: this process (one worker) or a pool of `workers` processes; no Ray import.
* `ray`: Ray tasks on the cluster at `ray_address` (else $CBTOOLS_RAY_ADDRESS, else a local Ray
  with this machine's cores, no dashboard). `shared` goes into the object store once, the
  shards out as task arguments, the results come back through the object store with at most
  `window` shards in flight, so the driver holds at most that many results at a time. A worker
  that dies mid-shard is retried (task retries); a shard that raises stops the stage.

How a stage runs is its placement (`executor`, `ray_address`): config fields like any other,
but they never change a result, so they are left out of provenance and cache keys
(`without_placement`). `run_stage` installs the placement of the stage it runs (`placement`);
the fan-out functions ask for `current(workers)`.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import sys
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from cbtools.errors import BadInput, CbtoolsError

EXECUTORS = ("local", "ray")
PLACEMENT_FIELDS = ("executor", "ray_address")
"""Config fields that say where a stage runs, not what it computes."""
ENV_ADDRESS = "CBTOOLS_RAY_ADDRESS"
TASK_RETRIES = 3
"""Times Ray reruns a shard whose worker process died."""
EXECUTOR_HELP = ("Where the shards run: local (processes on this machine) or ray (a Ray cluster, "
                 "--ray-address); the messages are the same.")
ADDRESS_HELP = (f"Ray cluster to run on with --executor ray (ray start --head prints it); "
                f"empty: ${ENV_ADDRESS}, else a local Ray with this machine's cores.")


class ShardFailed(CbtoolsError):
    """A shard raised: the stage stops with exit 1, naming the stage, shard and seed."""

    exit_code = 1


def without_placement(params: dict) -> dict:
    """A config's dict without its placement fields (provenance and cache keys)."""
    return {k: v for k, v in params.items() if k not in PLACEMENT_FIELDS}


def check_placement(executor, ray_address) -> None:
    """ValueError naming the field (the configs' __post_init__)."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if not isinstance(ray_address, str) or "\0" in ray_address or "\n" in ray_address:
        raise ValueError(f"ray_address must be an address such as 10.0.0.5:6379, got {ray_address!r}")


# -- the placement of the stage being run ---------------------------------------------------
@dataclass(frozen=True)
class Placement:
    executor: str = "local"
    ray_address: str = ""
    stage: str = ""
    seed: int | None = None
    quiet: bool = True


_PLACEMENT: contextvars.ContextVar[Placement | None] = contextvars.ContextVar("cbtools_placement",
                                                                             default=None)
_IN_SHARD: contextvars.ContextVar[bool] = contextvars.ContextVar("cbtools_in_shard", default=False)


@contextlib.contextmanager
def placement(cfg=None, *, stage: str = "", seed: int | None = None, quiet: bool = True):
    """Run the block as stage `stage`: its config's executor fields decide where shards go."""
    p = Placement(getattr(cfg, "executor", "local"), getattr(cfg, "ray_address", ""), stage, seed, quiet)
    token = _PLACEMENT.set(p)
    try:
        yield p
    finally:
        _PLACEMENT.reset(token)


def current(workers: int = 1, *, start_method: str = "spawn") -> Executor:
    """The executor of the stage being run: `workers` local processes unless it runs on Ray.
    Inside a shard (a nested fan-out) the work runs inline."""
    p = _PLACEMENT.get() or Placement()
    if _IN_SHARD.get():
        return LocalExecutor(1, stage=p.stage, seed=p.seed, quiet=True)
    if p.executor == "ray":
        return RayExecutor(p.ray_address, stage=p.stage, seed=p.seed, quiet=p.quiet)
    return LocalExecutor(workers, start_method, stage=p.stage, seed=p.seed, quiet=p.quiet)


# -- running one shard (in a worker, or here) -----------------------------------------------
@dataclass
class _Failure:
    index: int
    kind: str
    message: str
    trace: str
    passthrough: BaseException | None = None


def _call(fn: Callable, shared: tuple, index: int, shard: Any, passthrough: tuple) -> Any:
    """fn((shard, *shared)) (fn(shard) when nothing is shared); an exception comes back as a
    _Failure, so Ray never retries it (it would raise again; only a dead worker is retried)."""
    token = _IN_SHARD.set(True)
    try:
        return fn((shard, *shared)) if shared else fn(shard)
    except Exception as exc:  # noqa: BLE001 - reported with the shard named, below
        keep = exc if isinstance(exc, (CbtoolsError,) + tuple(passthrough)) else None
        return _Failure(index, type(exc).__name__, str(exc), traceback.format_exc(), keep)
    finally:
        _IN_SHARD.reset(token)


def _pool_call(args):
    return _call(*args)


class Executor:
    """Runs shards; `map` yields their results in shard order."""

    name = ""
    parallelism = 1
    """Shards that run at once (fan-out functions size their shards by it)."""

    def __init__(self, *, stage: str = "", seed: int | None = None, quiet: bool = True):
        self.stage, self.seed, self.quiet = stage or "stage", seed, quiet

    def map(self, fn: Callable, shards: Sequence, *, shared: tuple = (), bar: bool = True,
            passthrough: tuple = (), sizes: Sequence[int] | None = None, unit: str = "shard") -> Iterator:
        """fn((shard, *shared)) (or fn(shard)) for each shard, results in shard order. A shard that raises stops the
        map with ShardFailed (exit 1) naming it; a CbtoolsError or a `passthrough` type is
        raised as it was. `bar`: one progress display over the shards (unless quiet), counting
        shards, or with `sizes` (the work in each shard) that work in `unit`s ('trial')."""
        n = len(shards)
        run = self._run(fn, tuple(shared), list(shards), tuple(passthrough))
        results = _progress(run, self.stage, sizes, unit, n) if bar and not self.quiet and n > 1 else run
        try:
            for result in results:
                if isinstance(result, _Failure):
                    self._raise(result, n)
                yield result
        finally:  # stops the pool or cancels the outstanding tasks
            run.close()

    def _run(self, fn, shared, shards, passthrough) -> Iterator:
        raise NotImplementedError

    def _raise(self, f: _Failure, n: int):
        if f.passthrough is not None:
            raise f.passthrough
        seed = "" if self.seed is None else f", seed {self.seed}"
        print(f"{self.stage}: shard {f.index} traceback ({self.name} executor):\n{f.trace}", file=sys.stderr)
        raise ShardFailed(f"{self.stage}: shard {f.index} of {n}{seed} failed on the {self.name} "
                          f"executor: {f.kind}: {f.message}")


def _progress(results: Iterator, stage: str, sizes: Sequence[int] | None, unit: str, n: int) -> Iterator:
    """The shards' progress ('stage: trials k/N'), its ETA from the rate work completes at
    (cbtools.pipeline.progress, the display every stage uses)."""
    from cbtools.pipeline.progress import Progress, label

    sizes = [1] * n if sizes is None or len(sizes) != n else [max(0, int(s)) for s in sizes]
    with Progress(label(stage, "", unit or "shard"), sum(sizes), unit=unit or "shard") as p:
        p.begin()
        for k, result in enumerate(results):
            yield result
            p.update(sizes[k])


class LocalExecutor(Executor):
    """This process (workers=1) or a pool of `workers` processes ('spawn' or 'fork')."""

    name = "local"

    def __init__(self, workers: int = 1, start_method: str = "spawn", **kw):
        super().__init__(**kw)
        self.parallelism = max(1, int(workers))
        self.start_method = start_method

    def _run(self, fn, shared, shards, passthrough):
        if self.parallelism == 1 or len(shards) <= 1:
            for k, s in enumerate(shards):
                yield _call(fn, shared, k, s, passthrough)
            return
        import multiprocessing as mp

        with mp.get_context(self.start_method).Pool(min(self.parallelism, len(shards))) as pool:
            args = [(fn, shared, k, s, passthrough) for k, s in enumerate(shards)]
            yield from pool.imap(_pool_call, args, chunksize=1)


class RayExecutor(Executor):
    """Ray tasks on a cluster; results in shard order, at most `window` shards in flight."""

    name = "ray"

    def __init__(self, address: str = "", window: int | None = None, **kw):
        super().__init__(**kw)
        ray = connect(address)
        self.ray = ray
        self.parallelism = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.window = window or 2 * self.parallelism

    def _run(self, fn, shared, shards, passthrough):
        ray = self.ray
        task = _remote_call(ray)
        shared_ref = ray.put(shared)
        pending: dict[int, Any] = {}
        ready: dict[int, Any] = {}
        nxt = 0
        try:
            for k in range(len(shards)):
                while len(pending) + len(ready) >= self.window:
                    self._wait(pending, ready)
                    while nxt in ready:
                        yield self._get(ready.pop(nxt), nxt)
                        nxt += 1
                pending[k] = task.remote(fn, shared_ref, k, shards[k], passthrough)
            while pending or ready:
                if nxt not in ready:
                    self._wait(pending, ready)
                while nxt in ready:
                    yield self._get(ready.pop(nxt), nxt)
                    nxt += 1
        finally:  # a failure, Ctrl-C or a consumer that stops early: nothing keeps running
            for ref in pending.values():
                ray.cancel(ref, force=True)

    def _wait(self, pending: dict, ready: dict) -> None:
        done, _ = self.ray.wait(list(pending.values()), num_returns=1)
        for k in [k for k, ref in pending.items() if ref in done]:
            ready[k] = pending.pop(k)

    def _get(self, ref, k: int):
        from ray.exceptions import RayError

        try:
            return self.ray.get(ref)
        except RayError as exc:  # the worker died more often than TASK_RETRIES, or lost
            return _Failure(k, type(exc).__name__, str(exc).splitlines()[0] if str(exc) else "", str(exc))


_REMOTE: dict = {}


def _remote_call(ray):
    if "call" not in _REMOTE:
        _REMOTE["call"] = ray.remote(max_retries=TASK_RETRIES, retry_exceptions=False)(_call)
    return _REMOTE["call"]


def connect(address: str = ""):
    """The `ray` module, connected: to `address`, else $CBTOOLS_RAY_ADDRESS, else a local Ray
    with this machine's cores (no dashboard). BadInput (exit 2) when Ray is not installed."""
    try:
        import ray
    except ImportError:
        raise BadInput("--executor ray needs Ray, which is not installed: pip install 'cbtools[ray]'") from None
    if ray.is_initialized():
        return ray
    address = address or os.environ.get(ENV_ADDRESS, "")
    quiet = dict(log_to_driver=False, configure_logging=True, logging_level="ERROR")
    try:
        if address:
            ray.init(address=address, runtime_env=_runtime_env(), **quiet)
        else:
            ray.init(address="local", num_cpus=os.cpu_count(), include_dashboard=False, **quiet)
    except ConnectionError as exc:
        raise BadInput(f"--ray-address {address}: no Ray cluster answers there ({exc})") from None
    return ray


def _runtime_env() -> dict:
    """On a cluster the nodes get this driver's cbtools (their own numpy, torch, pybullet)."""
    import cbtools

    return {"py_modules": [os.path.dirname(cbtools.__file__)]}


def shutdown() -> None:
    """Disconnect from Ray if this process connected (tests, benchmarks)."""
    if "ray" in sys.modules and sys.modules["ray"].is_initialized():
        sys.modules["ray"].shutdown()
    _REMOTE.clear()
