"""Every command that reads logs, over the crafted-log corpus (tests/hostile_logs.py).

Each must end with exit 0 or 2 within a time limit: no traceback, one sentence on stderr,
no output or .partial left when it fails, no file written outside its output, no input
changed, no process left running. One worker process per command runs the whole corpus
(tests/corpus_worker.py), so the imports are paid once.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from cbtest import FIXTURES, ROOT

hostile_logs = pytest.importorskip("hostile_logs")

STANDARD = FIXTURES / "log" / "standard.mcap"
TRANSLATE = FIXTURES / "translate"

# command -> argv builder (log, output, topic); {out} is the case's output path.
COMMANDS = {
    "info": lambda log, out, topic: ["info", log],
    "info-json": lambda log, out, topic: ["info", log, "--json"],
    "export-csv": lambda log, out, topic: ["export", log, "-t", topic, "-f", "csv", "-o", out],
    "export-parquet": lambda log, out, topic: ["export", log, "-t", topic, "-o", out],
    "filter": lambda log, out, topic: ["filter", log, "-o", out],
    "merge": lambda log, out, topic: ["merge", log, "std.mcap", "-o", out],
    "view": lambda log, out, topic: ["view", log, "--save", out],
    "align": lambda log, out, topic: ["align", log, "-o", out, "--topic", "*"],
    "gc": lambda log, out, topic: ["gc", log, "-o", out, "--topic", "*"],
    "reproduce": lambda log, out, topic: ["reproduce", log, "-o", out],
    "refine": lambda log, out, topic: ["refine", log, "--cell", "3,1", "-o", out],
    "ik": lambda log, out, topic: ["ik", log, "-o", out, "--topic", "*"],
    "evaluate": lambda log, out, topic: ["evaluate", log, "-o", out, "--topic", "*"],
    "lfd-experiment": lambda log, out, topic: ["lfd-experiment", log, "-o", out, "--topic", "*",
                                               "--starts", "1", "--new-starts", "1",
                                               "--new-targets", "1", "--no-refine"],
    "annotate": lambda log, out, topic: ["annotate", log, "-o", out],
    "occlude": lambda log, out, topic: ["occlude", log, "-o", out],
    "twin-analyze": lambda log, out, topic: ["twin", "analyze", log],
    "twin-analyze-out": lambda log, out, topic: ["twin", "analyze", log, "-o", out],
    "twin-run": lambda log, out, topic: ["twin", "run", "--trajectory", log, "--duration", "0.3",
                                         "-o", out],
    "run-as-pipeline": lambda log, out, topic: ["run", log, "--out", "pipe_out"],
    # the pose estimators (issue 12): a crafted log as data, as images, as a model, as truth
    "train-2d": lambda log, out, topic: ["train-2d", log, "-o", out, "--epochs", "1", "--stacks", "1",
                                         "--width", "16", "--eval-frames", "0"],
    "infer-2d": lambda log, out, topic: ["infer-2d", FIXTURES / "infer-2d" / "model.mcap", log, "-o", out],
    "infer-2d-model": lambda log, out, topic: ["infer-2d", log, FIXTURES / "infer-2d" / "input.mcap",
                                               "-o", out],
    "train-3d": lambda log, out, topic: ["train-3d", log, "-o", out, "--epochs", "1", "--width", "16"],
    "infer-3d": lambda log, out, topic: ["infer-3d", FIXTURES / "infer-3d" / "model3d.mcap", log, "-o", out],
    "infer-3d-model": lambda log, out, topic: ["infer-3d", log, FIXTURES / "infer-3d" / "est2d.mcap",
                                               "-o", out],
    "imu-pose": lambda log, out, topic: ["imu-pose", log, "-o", out],
    "fuse": lambda log, out, topic: ["fuse", log, FIXTURES / "fuse" / "imu.mcap", "-o", out],
    "fuse-dnn-model": lambda log, out, topic: ["fuse", "--method", "dnn", "--model", log,
                                               FIXTURES / "fuse-dnn" / "est2d.mcap",
                                               FIXTURES / "fuse-dnn" / "imu.mcap", "-o", out],
    "score-pose": lambda log, out, topic: ["score-pose", log, "--json"],
    "score-pose-estimate": lambda log, out, topic: ["score-pose", FIXTURES / "annotate" / "golden.mcap",
                                                    log, "-o", out],
    # the visual method (issue 13): a crafted log as demonstrations, videos, model, scenes, policy
    "render-demos": lambda log, out, topic: ["render-demos", log, "-o", out, "--size", "16", "--frames", "3",
                                             "--topic", "*"],
    "train-ctrl": lambda log, out, topic: ["train-ctrl", log, "-o", out, "--iterations", "1", "--batch", "2"],
    "translate-model": lambda log, out, topic: ["translate", log, TRANSLATE / "videos.mcap",
                                                TRANSLATE / "scenes.mcap", "-o", out],
    "translate-videos": lambda log, out, topic: ["translate", TRANSLATE / "model.mcap", log,
                                                 TRANSLATE / "scenes.mcap", "-o", out],
    "translate-scenes": lambda log, out, topic: ["translate", TRANSLATE / "model.mcap",
                                                 TRANSLATE / "videos.mcap", log, "-o", out],
    "train-policy-scenes": lambda log, out, topic: ["train-policy", TRANSLATE / "model.mcap",
                                                    TRANSLATE / "videos.mcap", log, "-o", out,
                                                    "--timesteps", "16", "--n-steps", "16"],
    "run-ctrl-policy": lambda log, out, topic: ["run-ctrl", log, TRANSLATE / "scenes.mcap", "-o", out],
}
SUFFIX = {"export-csv": ".csv", "export-parquet": ".parquet", "view": ".rrd"}


def _first_topic(path: Path) -> str:
    """The corpus log's first topic, read with the mcap library itself (it may be broken)."""
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        topics = sorted(c.topic for c in summary.channels.values()) if summary else []
        return topics[0] if topics else "/x"
    except Exception:  # noqa: BLE001 - a broken file has no topic we can name
        return "/x"


def _tree(root: Path) -> dict[str, str]:
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and not p.is_symlink():
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("corpus")
    logs = hostile_logs.corpus(folder)
    assert len(logs) >= 15, sorted(logs)
    return folder, logs


@pytest.mark.timeout(900)
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_command_over_corpus(corpus, tmp_path, command):
    folder, logs = corpus
    before_corpus = _tree(folder)
    cases = []
    for name, log in sorted(logs.items()):
        cwd = tmp_path / name
        cwd.mkdir()
        shutil.copyfile(STANDARD, cwd / "std.mcap")
        out = cwd / ("out" + SUFFIX.get(command, ".mcap"))
        argv = [str(a) for a in COMMANDS[command](log, out, _first_topic(log))]
        cases.append({"id": name, "argv": argv, "cwd": str(cwd), "output": str(out)})
    cases_file, results_file = tmp_path / "cases.json", tmp_path / "results.json"
    cases_file.write_text(json.dumps(cases))
    env = {**os.environ, "NO_COLOR": "1", "RERUN_ANALYTICS": "0", "COLUMNS": "200"}
    proc = subprocess.Popen([sys.executable, str(ROOT / "tests" / "corpus_worker.py"),
                             str(cases_file), str(results_file)], cwd=tmp_path, env=env,
                            start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _stdout, stderr = proc.communicate(timeout=840)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"{command}: the corpus run did not end within 840 s")
    leftover = True
    try:
        os.killpg(proc.pid, 0)
    except ProcessLookupError:
        leftover = False
    if leftover:
        os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, f"worker failed:\n{stderr[-3000:]}"
    assert not leftover, f"{command}: a process was left running after the corpus run"
    results = {r["id"]: r for r in json.loads(results_file.read_text())}
    problems = []
    for case in cases:
        r, cwd, out = results[case["id"]], Path(case["cwd"]), Path(case["output"])
        where = f"{command} {case['id']}"
        if r["escaped"]:
            problems.append(f"{where}: {r['escaped'].strip().splitlines()[-1]}\n{r['escaped']}")
            continue
        if r["code"] not in (0, 2):
            problems.append(f"{where}: exit {r['code']}: {r['stderr'][-500:]}")
        lines = [ln for ln in r["stderr"].splitlines() if ln.strip()]
        if r["code"] == 2 and (len(lines) != 1 or "Traceback" in r["stderr"]):
            problems.append(f"{where}: expected one line on stderr, got:\n{r['stderr'][-1500:]}")
        shown = r["stderr"] + r.get("stdout", "")
        bad = sorted({repr(c) for c in shown if not c.isprintable() and c not in "\n\t"})
        if bad:
            problems.append(f"{where}: printed control characters {bad} (a log can drive the "
                            f"terminal):\n{shown[-800:]!r}")
        made = set(_tree(cwd)) - {"std.mcap"}
        allowed = {out.name} if r["code"] == 0 else set()
        if command == "run-as-pipeline" and r["code"] == 0:
            allowed = made
        if made - allowed:
            problems.append(f"{where}: exit {r['code']} left files {sorted(made - allowed)}")
    after_corpus = _tree(folder)
    if after_corpus != before_corpus:
        problems.append(f"{command}: the corpus folder changed: "
                        f"{sorted(set(after_corpus.items()) ^ set(before_corpus.items()))}")
    assert not problems, "\n".join(problems)
