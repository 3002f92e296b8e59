"""Progress as a user reads it in a log file: `cbtools run` says when each stage starts and
ends; a stage's progress is a plain line at most every CBTOOLS_PROGRESS_S seconds and one at
the end, with a rate and an ETA from the measured rate; --quiet says nothing."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cbtools.pipeline import progress as P

ROOT = Path(__file__).resolve().parent.parent
EXE = Path(sys.executable).parent / "cbtools"


def _run(args, tmp_path, **env) -> tuple[int, str]:
    err = tmp_path / "stderr.log"
    with open(err, "wb") as f:  # stderr a file, as in `make demo > log 2>&1`
        r = subprocess.run([str(EXE), *map(str, args)], stdout=subprocess.DEVNULL, stderr=f,
                           cwd=tmp_path, timeout=300, env={**os.environ, **env})
    return r.returncode, err.read_text()


def test_run_prints_each_stage_start_and_end(tmp_path):
    code, text = _run(["run", ROOT / "pipelines/quickstart.toml", "--out", tmp_path / "out"], tmp_path,
                      CBTOOLS_PROGRESS_S="0")
    assert code == 0, text
    lines = text.splitlines()
    for k, (name, command) in enumerate([("arm", "filter"), ("camera", "filter"), ("merged", "merge")]):
        start = f"[{k + 1}/3] {name} ({command}) started"
        assert start in lines, text
        end = [ln for ln in lines if ln.startswith(f"[{k + 1}/3] {name} ({command}) done in ")]
        assert len(end) == 1 and "messages=" in end[0], text
        assert lines.index(start) < lines.index(end[0])
    assert "[3/3] merged (merge) done in" in lines[-1] and "inputs=2, messages=90" in lines[-1]
    code, again = _run(["run", ROOT / "pipelines/quickstart.toml", "--out", tmp_path / "out"], tmp_path)
    assert code == 0 and again.splitlines() == ["[1/3] arm (filter) cached: topics=3, messages=60",
                                                "[2/3] camera (filter) cached: topics=2, messages=30",
                                                "[3/3] merged (merge) cached: inputs=2, messages=90"], again


def test_a_stage_progress_line_between_start_and_end(tmp_path):
    pipe = tmp_path / "p.toml"
    pipe.write_text(f'[[stage]]\nname = "pose"\ncommand = "imu-pose"\n'
                    f'inputs = ["{ROOT / "fixtures/imu-pose/input.mcap"}"]\n')
    code, text = _run(["run", pipe, "--out", tmp_path / "out"], tmp_path, CBTOOLS_PROGRESS_S="0")
    assert code == 0, text
    lines = text.splitlines()
    assert lines[0] == "[1/1] pose (imu-pose) started" and lines[-1].startswith("[1/1] pose (imu-pose) done in ")
    prog = [ln for ln in lines[1:-1] if ln.startswith("imu-pose: tf ")]
    assert prog and "/s" in prog[-1], text
    assert "\x1b" not in text and "\r" not in text       # no terminal codes in a log file


def test_a_short_stage_prints_only_its_stage_lines_and_quiet_nothing(tmp_path):
    pipe = tmp_path / "p.toml"
    pipe.write_text(f'[[stage]]\nname = "pose"\ncommand = "imu-pose"\n'
                    f'inputs = ["{ROOT / "fixtures/imu-pose/input.mcap"}"]\n')
    code, text = _run(["run", pipe, "--out", tmp_path / "out"], tmp_path)
    assert code == 0, text
    assert [ln.split(" done in")[0] for ln in text.splitlines()] == ["[1/1] pose (imu-pose) started",
                                                                     "[1/1] pose (imu-pose)"], text
    code, quiet = _run(["run", pipe, "--out", tmp_path / "out2", "--quiet"], tmp_path, CBTOOLS_PROGRESS_S="0")
    assert code == 0 and quiet == "", quiet


# -- the display itself, on a fake clock -------------------------------------------------------
class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def _progress(total=250, interval=30.0, **kw):
    clock, out = Clock(), io.StringIO()
    p = P.Progress("lfd-experiment: trials", total, stream=out, terminal=False, clock=clock,
                   interval=interval, **kw)
    return p, clock, out


def test_lines_at_most_every_interval_and_at_the_end():
    p, clock, out = _progress()
    p.begin()
    for _ in range(40):           # 2 a second: 20 s, no line yet
        clock.t += 0.5
        p.update()
    assert out.getvalue() == ""
    for _ in range(21):           # at 30 s: one line
        clock.t += 0.5
        p.update()
    assert out.getvalue().splitlines() == ["lfd-experiment: trials 60/250 (24%), 2/s, ETA 1m35s"]
    for _ in range(10):           # 5 s more: no new line
        clock.t += 0.5
        p.update()
    assert len(out.getvalue().splitlines()) == 1
    p.close()
    assert out.getvalue().splitlines()[-1] == "lfd-experiment: trials 71/250 (28%), 2/s, in 36s"
    p.close()                     # once
    assert len(out.getvalue().splitlines()) == 2


def test_eta_from_the_measured_rate_of_bursts():
    """Work that completes in bursts (shards from a pool): the ETA is the remaining work over
    the overall rate, not over the last burst."""
    p, clock, out = _progress(total=8, interval=0, unit="shard")
    p.begin()
    clock.t += 60
    p.update(2)                   # two shards after a minute, then two more at once
    clock.t += 0.01
    p.update(2)
    assert p.eta() == pytest.approx(4 / (4 / 60.01))
    assert out.getvalue().splitlines()[-1] == "lfd-experiment: trials 4/8 (50%), 15s/shard, ETA 1m00s"


def test_postfix_and_unit_rates():
    p, clock, out = _progress(total=20, interval=0, unit="epoch")
    p.begin()
    clock.t += 48
    p.set_postfix(loss=0.0123, val_pck=0.5)
    p.update()
    assert out.getvalue().splitlines()[-1] == \
        "lfd-experiment: trials 1/20 (5%), 48s/epoch, ETA 15m12s, loss 0.0123, val_pck 0.5"
    history = [{"loss": 0.5}]
    p2, clock2, out2 = _progress(total=None, interval=0, postfix=lambda: history[-1])
    p2.begin()
    clock2.t += 2
    p2.update(5)
    assert out2.getvalue().splitlines() == ["lfd-experiment: trials 5, 2.5/s, loss 0.5"]


def test_quiet_and_unstarted_say_nothing():
    p, clock, out = _progress(quiet=True, interval=0)
    for _ in P.Tracked(range(5), p):
        clock.t += 1
    p2, _, out2 = _progress(interval=0)
    p2.close()                    # never iterated
    assert out.getvalue() == "" and out2.getvalue() == ""


def test_tracked_counts_items_and_ends_with_a_line():
    clock, out = Clock(), io.StringIO()
    bar = P.track(range(3), "train-2d", "train-2d", unit="epoch", stream=out, terminal=False,
                  clock=clock, interval=15)
    for _ in bar:
        clock.t += 10
        P.set_postfix(bar, loss=0.25)
    assert out.getvalue().splitlines() == ["train-2d: epochs 2/3 (67%), 10s/epoch, ETA 10s, loss 0.25",
                                           "train-2d: epochs 3/3 (100%), 10s/epoch, in 30s, loss 0.25"]
    P.set_postfix(range(3), loss=1.0)      # a plain iterable (a silent default): nothing happens


def test_a_short_task_says_nothing_and_an_error_adds_no_line():
    clock, out = Clock(), io.StringIO()
    for _ in P.track(range(3), "ik", stream=out, terminal=False, clock=clock, interval=30):
        clock.t += 1
    assert out.getvalue() == ""

    def failing():
        yield 1
        yield 2
        raise ValueError("bad message")

    with pytest.raises(ValueError):
        for _ in P.track(failing(), "ik", stream=out, terminal=False, clock=clock, interval=0):
            clock.t += 1
    assert out.getvalue().splitlines() == ["ik 1, 1/s", "ik 2, 1/s"]


@pytest.mark.parametrize("s,text", [(0.04, "0.04s"), (4.24, "4.2s"), (45.4, "45s"), (100, "1m40s"),
                                    (3599.6, "1h00m"), (7500, "2h05m"), (float("nan"), "?")])
def test_durations(s, text):
    assert P.fmt_duration(s) == text


@pytest.mark.parametrize("args,text", [(("train-2d", "train-2d", "epoch"), "train-2d: epochs"),
                                       (("imu-pose", "imu-pose: tf", ""), "imu-pose: tf"),
                                       (("lfd-experiment", "", "start"), "lfd-experiment: starts"),
                                       (("ik", "ik", ""), "ik"),
                                       (("collect-demos", "writing demonstrations", ""),
                                        "collect-demos: writing demonstrations")])
def test_labels_name_the_stage(args, text):
    assert P.label(*args) == text


@pytest.mark.parametrize("value,expected", [("0", 0.0), ("2.5", 2.5), ("", P.INTERVAL_S), ("-1", P.INTERVAL_S),
                                            ("soon", P.INTERVAL_S), ("inf", P.INTERVAL_S)])
def test_interval_override(monkeypatch, value, expected):
    monkeypatch.setenv(P.ENV_INTERVAL, value)
    assert P.interval_s() == expected


def test_the_shard_display_counts_the_work_in_each_shard(monkeypatch, capsys):
    from cbtools.pipeline.executors import LocalExecutor

    monkeypatch.setenv(P.ENV_INTERVAL, "0")
    ex = LocalExecutor(1, stage="lfd-experiment", quiet=False)
    shards = [[1, 2, 3], [4], [5, 6]]
    assert list(ex.map(sum, shards, sizes=[len(s) for s in shards], unit="start")) == [6, 4, 11]
    lines = capsys.readouterr().err.splitlines()
    assert [ln.split(",")[0] for ln in lines] == ["lfd-experiment: starts 3/6 (50%)",
                                                  "lfd-experiment: starts 4/6 (67%)",
                                                  "lfd-experiment: starts 6/6 (100%)"], lines
    assert "ETA" in lines[0] and " in " in lines[-1]
    assert list(LocalExecutor(1, stage="x", quiet=True).map(sum, shards)) == [6, 4, 11]
    assert capsys.readouterr().err == ""
