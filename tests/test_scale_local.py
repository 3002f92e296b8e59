"""The executor interface without Ray (issue 14): shard order, a failing shard named, placement
fields kept out of provenance and cache keys, `--executor ray` without Ray, --help stays light."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from cbtools.errors import BadInput
from cbtools.pipeline import executors as X

from cbtest import ROOT, assert_clean_failure


def slow_square(x: int) -> int:
    time.sleep(0.02 * (4 - x))        # later shards finish first
    return x * x


def square_or_fail(args):
    x, bad = args
    if x == bad:
        raise RuntimeError(f"no square for {x}")
    if x == -bad:
        raise BadInput(f"--x {x}: a bad input, not a bug")
    return x * x


def nested(x: int) -> tuple[str, int]:
    ex = X.current(4)
    return ex.name, ex.parallelism


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_in_shard_order(workers):
    ex = X.LocalExecutor(workers, "fork", stage="t")
    assert list(ex.map(slow_square, [0, 1, 2, 3])) == [0, 1, 4, 9]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_shard_is_named_with_its_seed(workers, capsys):
    ex = X.LocalExecutor(workers, "fork", stage="demo-stage", seed=9)
    with pytest.raises(X.ShardFailed) as e:
        list(ex.map(square_or_fail, [0, 1, 2], shared=(1,)))
    assert e.value.exit_code == 1
    assert str(e.value) == ("demo-stage: shard 1 of 3, seed 9 failed on the local executor: "
                            "RuntimeError: no square for 1")
    assert "Traceback" in capsys.readouterr().err        # a bug keeps its traceback
    with pytest.raises(BadInput, match="--x -2: a bad input"):   # bad input stays bad input (exit 2)
        list(ex.map(square_or_fail, [0, -2], shared=(2,)))


def test_a_nested_fan_out_runs_inline():
    with X.placement(stage="s"):
        assert X.current(3).parallelism == 3
        assert list(X.current(2, start_method="fork").map(nested, [0, 1])) == [("local", 1)] * 2


def test_placement_is_neither_provenance_nor_cache_key(tmp_path):
    from cbtools.lfd.execution.config import EvaluateStageConfig
    from cbtools.lfd.experiment.config import ExperimentStageConfig
    from cbtools.pipeline.runner import cache_key
    from cbtools.pipeline.spec import StageEntry
    from cbtools.pose.collect.config import CollectConfig
    from cbtools.stage import config_dict

    for cls in (EvaluateStageConfig, ExperimentStageConfig, CollectConfig):
        cfg = cls(executor="ray", ray_address="10.0.0.5:6379")
        assert not set(X.PLACEMENT_FIELDS) & set(config_dict(cfg)), cls
    params = {"frames": 4, "size": 32}
    keys = {cache_key(StageEntry("a", "collect-excavator", [], {**params, **extra}, 0), [])
            for extra in ({}, {"executor": "ray"}, {"executor": "local", "ray_address": "h:1"})}
    assert len(keys) == 1
    assert cache_key(StageEntry("a", "collect-excavator", [], {**params, "workers": 2}, 0), []) not in keys


def test_bad_placement_is_refused(tmp_path, cli):
    from cbtools.stage import run_stage

    with pytest.raises(BadInput, match="executor: expected one of local, ray, got 'spark'"):
        run_stage("collect-excavator", [], tmp_path / "x.mcap", {"executor": "spark"})
    out = tmp_path / "x.mcap"
    r = cli("collect-excavator", "-o", out, "--executor", "spark")
    assert r.returncode == 2 and "spark" in r.stderr
    r = cli("run", ROOT / "pipelines" / "quickstart.toml", "--out", tmp_path / "o", "--executor", "spark")
    assert_clean_failure(r, "--executor 'spark'", "local, ray")


NO_RAY = "import sys\nsys.modules['ray'] = None\nfrom cbtools.cli import main\nmain({argv!r})\n"


def _without_ray(*argv) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", NO_RAY.format(argv=[str(a) for a in argv])],
                          capture_output=True, text=True, timeout=300)


def test_executor_ray_without_ray_is_one_sentence(tmp_path):
    r = _without_ray("run", ROOT / "pipelines" / "quickstart.toml", "--out", tmp_path / "o", "--executor", "ray")
    assert_clean_failure(r, "--executor ray needs Ray", "pip install 'cbtools[ray]'")
    out = tmp_path / "c.mcap"
    r = _without_ray("collect-excavator", "-o", out, "--frames", "2", "--size", "16", "--executor", "ray")
    assert_clean_failure(r, "--executor ray needs Ray", out=out)


def test_help_does_not_import_ray():
    code = ("import sys\nfrom cbtools.cli import main\n"
            "for argv in (['--help'], ['run', '--help'], ['collect-excavator', '--help'], "
            "['lfd-experiment', '--help'], ['evaluate', '--help']):\n"
            "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
            "assert 'ray' not in sys.modules, 'ray imported'\nassert 'torch' not in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "--executor" in r.stdout and "--ray-address" in r.stdout
