"""Shards on Ray (issue 14): the same decoded messages as local 1 and 2 processes, a two-node
cluster, a worker killed mid-run, a shard that raises, pipeline stages run concurrently.

Every test here starts its own small Ray and shuts it down; a file lock keeps two xdist
workers from running Ray at once (each uses both cores)."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from cbtest import ROOT

ray = pytest.importorskip("ray")

from cbtools.log import LogReader
from cbtools.log.compare import _diff
from cbtools.pipeline import executors
from cbtools.stage import run_stage

COLLECT = dict(machine="kuka-bucket", frames=12, size=32, triggers=3, imu_rate=10.0, joint_rate=5.0)
"""4 runs (shards) of 3 frames at 32 px."""
LFD = dict(starts=1, new_starts=1, new_targets=1, cell="simple", variants=False, refine=False, n=300)
"""One demonstrated cell: 1 start x 3 methods + 1 new start x 1 new target x 2 = 5 trials."""


@pytest.fixture(autouse=True)
def one_ray_at_a_time(tmp_path_factory):
    lock = tmp_path_factory.getbasetemp().parent / "cbtools-ray.lock"
    with open(lock, "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            executors.shutdown()
            fcntl.flock(f, fcntl.LOCK_UN)

def start_ray(num_cpus: int = 2):
    ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)


@pytest.fixture
def ray_shards(monkeypatch):
    """Counts the shards the Ray executor hands out (so a test knows Ray ran them)."""
    sent = []
    real = executors.RayExecutor._run

    def counting(self, fn, shared, shards, passthrough):
        sent.extend(shards)
        yield from real(self, fn, shared, shards, passthrough)

    monkeypatch.setattr(executors.RayExecutor, "_run", counting)
    return sent

def decoded(path: Path) -> list:
    with LogReader(path) as r:
        return [(m.topic, m.log_time_ns, m.msg) for m in r.messages()]

def same_messages(a: Path, b: Path) -> list[str]:
    """Differences between the decoded messages of two logs (exact: tolerance 0)."""
    ma, mb = decoded(a), decoded(b)
    if [(t, n) for t, n, _ in ma] != [(t, n) for t, n, _ in mb]:
        return [f"topics/times differ: {len(ma)} vs {len(mb)} messages"]
    out: list[str] = []
    for i, ((topic, t, x), (_, _, y)) in enumerate(zip(ma, mb)):
        _diff(x, y, f"message {i} ({topic} @ {t})", 0.0, out)
    return out

def test_collect_excavator_same_messages_local_1_2_and_ray(tmp_path, ray_shards):
    outs = {}
    for name, extra in (("local1", {}), ("local2", {"workers": 2})):
        outs[name] = tmp_path / f"{name}.mcap"
        run_stage("collect-excavator", [], outs[name], {**COLLECT, **extra}, seed=3)
    start_ray(2)   # after the forked local pools: no fork of a process running Ray
    outs["ray"] = tmp_path / "ray.mcap"
    run_stage("collect-excavator", [], outs["ray"], {**COLLECT, "executor": "ray"}, seed=3)
    assert len(ray_shards) == 4
    n = len(decoded(outs["local1"]))
    assert n > 12 * 3
    for name in ("local2", "ray"):
        assert not same_messages(outs["local1"], outs[name]), (name, same_messages(outs["local1"], outs[name]))

def test_lfd_experiment_same_messages_local_1_2_and_ray(tmp_path, ray_shards):
    demos = tmp_path / "demos.mcap"
    run_stage("collect-demos", [], demos, {"targets": "2,0", "per_target": 2, "samples_min": 500,
                                           "samples_max": 800}, seed=0)
    outs = {}
    for name, extra in (("local1", {}), ("local2", {"processes": 2}), ("ray", {"executor": "ray"})):
        if name == "ray":
            start_ray(2)
        outs[name] = tmp_path / f"{name}.mcap"
        run_stage("lfd-experiment", [demos], outs[name], {**LFD, **extra}, seed=0)
    assert ray_shards
    with LogReader(outs["ray"]) as r:
        assert "executor" not in r.provenance()["params"]     # where it ran is not a parameter
    for name in ("local2", "ray"):
        assert not same_messages(outs["local1"], outs[name]), name

def test_evaluate_same_messages_local_and_ray(tmp_path, ray_shards):
    joints = ROOT / "fixtures" / "ik" / "golden.mcap"         # one trial; three copies of it
    outs = {}
    for name, extra in (("local1", {}), ("ray", {"executor": "ray"})):
        if name == "ray":
            start_ray(2)
        outs[name] = tmp_path / f"{name}.mcap"
        run_stage("evaluate", [joints] * 3, outs[name], {"method": "gco", **extra})
    assert len(ray_shards) == 2
    assert not same_messages(outs["local1"], outs["ray"])


def _descends_from_us(pid: int) -> bool:
    """Whether this test process is an ancestor of `pid` (the Ray it started: its raylet and
    workers are our descendants), so a Ray run by another test worker (xdist) is not seen."""
    me = os.getpid()
    while pid > 1:
        if pid == me:
            return True
        try:
            pid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            return False
    return False


def _ray_workers_running_a_shard() -> list[int]:
    """PIDs of this test's Ray workers executing a shard (Ray titles them 'ray::_call')."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if (d / "cmdline").read_bytes().startswith(b"ray::_call") and _descends_from_us(int(d.name)):
                    pids.append(int(d.name))
            except OSError:
                continue
    return pids

def test_two_node_cluster_survives_a_killed_worker(tmp_path):
    from ray.cluster_utils import Cluster

    local = tmp_path / "local.mcap"
    params = {**COLLECT, "frames": 24, "size": 48}          # 8 shards
    run_stage("collect-excavator", [], local, params, seed=5)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    cluster.add_node(num_cpus=1)
    killed: list[int] = []
    try:
        cluster.wait_for_nodes()

        def kill_one():
            deadline = time.time() + 60
            while time.time() < deadline and not killed:
                pids = _ray_workers_running_a_shard()
                if pids:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                time.sleep(0.05)

        killer = threading.Thread(target=kill_one, daemon=True)
        killer.start()
        out = tmp_path / "cluster.mcap"
        run_stage("collect-excavator", [], out, {**params, "executor": "ray", "ray_address": cluster.address},
                  seed=5)
        killer.join(5)
        assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    finally:
        executors.shutdown()
        cluster.shutdown()
    assert killed, "no Ray worker was seen running a shard"
    assert not same_messages(local, out)

def test_a_shard_that_raises_names_it_and_leaves_no_output(tmp_path, monkeypatch, capsys):
    from cbtools.cli import main
    from cbtools.log.atomic import partials
    from cbtools.pose.collect import collect

    real = collect._render_run

    def flaky(args):          # a local function: Ray ships it by value
        if args[0].run == 2:
            raise RuntimeError("the renderer fell over")
        return real(args)

    monkeypatch.setattr(collect, "_render_run", flaky)
    start_ray(2)
    for executor in ("local", "ray"):
        out = tmp_path / f"{executor}.mcap"
        argv = ["collect-excavator", "-o", str(out), "--seed", "7", "--executor", executor]
        for k, v in COLLECT.items():
            argv += [f"--{k.replace('_', '-')}", str(v)]
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 1
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert "collect-excavator: shard 2 of 4, seed 7 failed" in err and "the renderer fell over" in err, err
        assert executor in err
        assert not out.exists() and not partials(out)

def test_ctrl_c_cancels_the_shards_and_leaves_no_partial(tmp_path, monkeypatch):
    import _thread

    # Ctrl-C as a terminal delivers it: Python's own SIGINT handler. interrupt_main() does
    # nothing where SIGINT is ignored, as it can be in a pytest-xdist worker after other tests.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _ctrl_c_case(tmp_path, monkeypatch, _thread)
    finally:
        signal.signal(signal.SIGINT, previous)


def _ctrl_c_case(tmp_path, monkeypatch, _thread):

    from cbtools.log.atomic import partials
    from cbtools.pose.collect import collect

    real = collect._render_run

    def slow(args):
        time.sleep(3)
        return real(args)

    monkeypatch.setattr(collect, "_render_run", slow)
    start_ray(2)

    def ctrl_c_once_a_shard_runs():
        deadline = time.time() + 60
        while time.time() < deadline and not _ray_workers_running_a_shard():
            time.sleep(0.05)
        _thread.interrupt_main()

    threading.Thread(target=ctrl_c_once_a_shard_runs, daemon=True).start()
    out = tmp_path / "c.mcap"
    with pytest.raises(KeyboardInterrupt):
        run_stage("collect-excavator", [], out, {**COLLECT, "executor": "ray"}, seed=1)
    assert not out.exists() and not partials(out)
    deadline = time.time() + 10            # the cancelled tasks' workers are killed
    while _ray_workers_running_a_shard() and time.time() < deadline:
        time.sleep(0.1)
    assert not _ray_workers_running_a_shard()


def test_run_executor_ray_runs_independent_stages_at_once_and_caches_alike(tmp_path):
    from cbtools.pipeline.runner import run_file

    p = tmp_path / "two.toml"
    stage = ('[[stage]]\nname = "{name}"\ncommand = "collect-excavator"\nseed = {seed}\n[stage.params]\n'
             + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in COLLECT.items()))
    p.write_text(stage.format(name="a", seed=1) + stage.format(name="b", seed=2)
                 + '[[stage]]\nname = "both"\ncommand = "merge"\ninputs = ["@a", "@b"]\n')
    start_ray(2)
    runs = run_file(p, tmp_path / "ray", quiet=True, executor="ray")
    assert [(r.name, r.status) for r in runs] == [("a", "ran"), ("b", "ran"), ("both", "ran")]
    a, b, both = runs
    assert a.started < b.ended and b.started < a.ended, "the independent stages did not overlap"
    assert both.started >= max(a.ended, b.ended)
    assert [r.status for r in run_file(p, tmp_path / "ray", quiet=True, executor="ray")] == ["cached"] * 3
    executors.shutdown()
    # the local runner finds the same keys and records: nothing to redo
    assert [r.status for r in run_file(p, tmp_path / "ray", quiet=True)] == ["cached"] * 3
    records = {n: json.loads((tmp_path / "ray" / ".cache" / f"{n}.json").read_text()) for n in ("a", "b", "both")}
    assert records["both"]["figures"] == both.figures and both.figures["inputs"] == 2
