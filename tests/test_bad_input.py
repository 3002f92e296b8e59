"""Each bad input: exit 2, one sentence naming the file/topic, no traceback, no output left."""

import shutil
from dataclasses import dataclass

import pytest

from cbtools.errors import BadInput
from cbtools.log import LogReader
from cbtools.stage import StageContext, run_stage, stage

from cbtest import FIXTURES
from cbtest import assert_clean_failure as _assert_clean_failure

STANDARD = FIXTURES / "log" / "standard.mcap"


@pytest.fixture
def bad_files(tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    text = tmp_path / "notes.mcap"
    text.write_text("these are my notes, not a log\n" * 20)
    cut = tmp_path / "cut.mcap"
    data = STANDARD.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    return {"empty": (empty, "file is empty"), "not-mcap": (text, "not an MCAP file"),
            "truncated": (cut, "cut off")}


@pytest.mark.parametrize("kind", ["empty", "not-mcap", "truncated"])
@pytest.mark.parametrize("command", ["info", "filter", "export", "view"])
def test_damaged_inputs(cli, tmp_path, bad_files, kind, command):
    path, needle = bad_files[kind]
    before = path.read_bytes()
    out = tmp_path / "out.x"
    args = {"info": ["info", path], "filter": ["filter", path, "-o", out],
            "export": ["export", path, "-t", "/tf", "-o", out],
            "view": ["view", path, "--save", out]}[command]
    _assert_clean_failure(cli(*args), str(path), needle, out=out)
    assert path.read_bytes() == before


def test_missing_topic_lists_the_topics(cli, tmp_path):
    out = tmp_path / "x.csv"
    r = cli("export", STANDARD, "-t", "/nope", "--format", "csv", "-o", out)
    _assert_clean_failure(r, "'/nope' is not in the log", "/joint_states, /status", out=out)


def test_output_equal_to_input_is_refused_and_input_kept(cli, tmp_path):
    log = tmp_path / "mine.mcap"
    shutil.copyfile(STANDARD, log)
    before = log.read_bytes()
    r = cli("filter", log, "-o", log, "--force")
    _assert_clean_failure(r, "output path is also an input")
    assert log.read_bytes() == before


@pytest.mark.parametrize("where", ["missing-dir", "file-as-dir", "proc"])
def test_unwritable_output_directory(cli, tmp_path, where):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = {"missing-dir": tmp_path / "no" / "such" / "out.mcap",
           "file-as-dir": blocker / "out.mcap",
           "proc": __import__("pathlib").Path("/proc/cbtools_out.mcap")}[where]
    r = cli("filter", STANDARD, "-o", out)
    _assert_clean_failure(r, str(out), out=out)


def test_existing_output_needs_force(cli, tmp_path):
    out = tmp_path / "keep.mcap"
    out.write_bytes(b"precious")
    r = cli("filter", STANDARD, "-o", out)
    _assert_clean_failure(r, "--force")
    assert out.read_bytes() == b"precious"


@dataclass(frozen=True)
class _NeedsJoints:
    topic: str = "/status"


@stage("test-needs-joints", config=_NeedsJoints)
def _needs_joints(ctx: StageContext, cfg: _NeedsJoints) -> dict:
    with LogReader(ctx.inputs[0]) as r:
        r.require(cfg.topic, "sensor_msgs/msg/JointState")
    with ctx.writer():
        pass
    return {}


def test_wrong_message_type_names_topic_and_types(tmp_path, capsys):
    from cbtools.cli import main

    out = tmp_path / "o.mcap"
    with pytest.raises(BadInput, match="'/status' carries std_msgs/msg/String, expected "
                                       "sensor_msgs/msg/JointState"):
        run_stage("test-needs-joints", [STANDARD], out)
    assert not out.exists()
    # and through the CLI's one error boundary: exit 2, one line
    import typer

    from cbtools import cli as cli_module

    @cli_module.app.command("test-needs-joints")
    def _cmd(log: str, output: str = typer.Option(..., "-o")):
        """A test's command (removed again below: the app is shared by every test here)."""
        from cbtools.cli_util import invoke
        invoke("test-needs-joints", [log], output, {})

    try:
        with pytest.raises(SystemExit) as exc:
            main(["test-needs-joints", str(STANDARD), "-o", str(out)])
    finally:
        cli_module.app.registered_commands[:] = [
            c for c in cli_module.app.registered_commands if c.name != "test-needs-joints"]
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected sensor_msgs/msg/JointState" in err[0]
    assert not out.exists()


def test_unknown_parameter_is_named():
    with pytest.raises(BadInput, match="unknown parameter.*bogus.*it takes: end_ns, exclude"):
        run_stage("filter", [STANDARD], "/tmp/never.mcap", {"bogus": 1})


def test_real_stage_wrong_message_type(cli, tmp_path):
    """align needs PoseStamped demonstrations; a JointState topic is named as such."""
    out = tmp_path / "aligned.mcap"
    r = cli("align", STANDARD, "--topic", "/joint_states", "-o", out)
    _assert_clean_failure(r, "'/joint_states' carries sensor_msgs/msg/JointState",
                          "expected geometry_msgs/msg/PoseStamped", out=out)


def test_file_size_limit_is_one_sentence_and_no_output(tmp_path):
    """A write the machine refuses (here RLIMIT_FSIZE -> EFBIG, as a full disk gives ENOSPC)."""
    import resource
    import signal
    import subprocess
    import sys
    from pathlib import Path

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2048, 2048))

    out = tmp_path / "out.mcap"
    exe = Path(sys.executable).parent / "cbtools"
    r = subprocess.run([str(exe), "filter", str(STANDARD), "-o", str(out)], capture_output=True,
                       text=True, preexec_fn=limit, timeout=120)
    _assert_clean_failure(r, "nothing was written", out=out)
    assert not list(tmp_path.iterdir())
