"""Outputs under hostile conditions: concurrent writers, planted links, special files, kill -9.

Each writer has its own exclusively created `OUT.<token>.partial`; without --force the
final step never replaces a file another writer produced meanwhile; outputs that are not
regular files are refused; leftovers of dead writers neither block nor get written through.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cbtools.errors import BadInput
from cbtools.log import LogReader, LogWriter
from cbtools.log.atomic import AtomicFile, partials, remove_stale_partials

from cbtest import FIXTURES, run_cli
from cbtest import assert_clean_failure as _one_line_exit_2

STANDARD = FIXTURES / "log" / "standard.mcap"


def _strings(path: Path) -> list[str]:
    with LogReader(path) as r:
        return [m.msg.data for m in r.messages("/who")]


def _race(out: Path, force: bool):
    """Two writers of `out`, both open and half-written before either closes; "a" closes
    first. Returns {label: "ok" or the BadInput}."""
    opened, written = threading.Barrier(2), threading.Barrier(2)
    results: dict[str, object] = {}

    first_closed = threading.Event()

    def writer(label: str, second: bool):
        try:
            w = LogWriter(out, force=force)
        except BaseException as exc:  # noqa: BLE001  # pragma: no cover - what the thread raised, for the assertions
            results[label] = exc
            opened.abort()
            return
        opened.wait(timeout=30)
        for i in range(200):
            w.write("/who", "std_msgs/msg/String", {"data": f"{label}{i}"}, log_time_ns=i)
        written.wait(timeout=30)  # both hold an open, half-written output here
        if second:  # a fixed order of closing, so the test is deterministic
            first_closed.wait(timeout=30)
        try:
            w.close()
            results[label] = "ok"
        except BadInput as exc:
            results[label] = exc
        finally:
            first_closed.set()

    threads = [threading.Thread(target=writer, args=("a", False)),
               threading.Thread(target=writer, args=("b", True))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    return results


def test_concurrent_writers_one_wins_and_output_is_whole(tmp_path):
    out = tmp_path / "same.mcap"
    results = _race(out, force=False)
    assert results["a"] == "ok", results
    assert isinstance(results["b"], BadInput)
    assert str(results["b"]) == (f"{out}: another process wrote this output while this one "
                                 "ran; nothing was overwritten")
    assert _strings(out) == [f"a{i}" for i in range(200)]  # the winner's, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same.mcap"]  # no .partial left


def test_concurrent_writers_with_force_last_one_wins_whole(tmp_path):
    out = tmp_path / "same.mcap"
    out.write_bytes(b"old")
    results = _race(out, force=True)
    assert results == {"a": "ok", "b": "ok"}
    assert _strings(out) == [f"b{i}" for i in range(200)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same.mcap"]


def test_two_commands_same_output_exactly_one_succeeds(tmp_path):
    """Real processes: whether they overlap or not, one wins, one exits 2, the log is whole."""
    out = tmp_path / "o.mcap"
    exe = Path(sys.executable).parent / "cbtools"
    procs = [subprocess.Popen([str(exe), "filter", str(STANDARD), "-o", str(out)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    done = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(c for c, _ in done)
    assert codes == [0, 2], done
    loser = next(err for c, err in done if c == 2)
    assert "Traceback" not in loser and str(out) in loser
    assert ("another process wrote this output" in loser) or ("output exists" in loser)
    with LogReader(out) as r:
        assert sum(c.count for c in r.channels()) > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.mcap"]


def test_planted_partial_link_is_not_written_through(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"someone's data")
    out = tmp_path / "o.mcap"
    legacy = tmp_path / "o.mcap.partial"
    legacy.symlink_to(victim)
    planted = tmp_path / ("o.mcap." + "0" * 16 + ".partial")  # looks like one of ours
    planted.symlink_to(victim)
    r = run_cli("filter", STANDARD, "-o", out)
    assert r.returncode == 0, r.stderr
    assert victim.read_bytes() == b"someone's data"
    assert legacy.is_symlink() and planted.is_symlink()  # not ours: not deleted either
    with LogReader(out) as reader:
        assert reader.channels()


def test_planted_regular_partial_is_kept(tmp_path):
    out = tmp_path / "o.mcap"
    other = tmp_path / "o.mcap.partial"
    other.write_bytes(b"another tool's temporary file")
    with LogWriter(out) as w:
        w.write("/who", "std_msgs/msg/String", {"data": "x"}, log_time_ns=0)
    assert other.read_bytes() == b"another tool's temporary file"
    assert _strings(out) == ["x"]


def test_export_and_view_never_write_through_planted_links(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"keep me")
    csv = tmp_path / "t.csv"
    (tmp_path / "t.csv.partial").symlink_to(victim)
    r = run_cli("export", STANDARD, "-t", "/joint_states", "-f", "csv", "-o", csv)
    assert r.returncode == 0, r.stderr
    assert victim.read_bytes() == b"keep me"
    assert csv.read_text().startswith("log_time")
    rrd = tmp_path / "x.rrd"
    (tmp_path / "x.rrd.partial").symlink_to(victim)
    r = run_cli("view", STANDARD, "--save", rrd)
    assert r.returncode == 0, r.stderr
    assert victim.read_bytes() == b"keep me" and rrd.stat().st_size > 1000
    leftovers = sorted(p.name for p in tmp_path.iterdir())
    assert leftovers == ["t.csv", "t.csv.partial", "victim.txt", "x.rrd", "x.rrd.partial"]


def _device(tmp_path: Path) -> Path:
    """A character device to aim at: our own copy of /dev/full when we may make one."""
    node = tmp_path / "full"
    try:
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 7))
        return node
    except (PermissionError, OSError):
        return Path("/dev/full")  # not replaceable without root anyway


@pytest.mark.parametrize("kind", ["device", "fifo", "symlink", "dir-link"])
def test_special_outputs_are_refused_even_with_force(tmp_path, kind):
    target = tmp_path / "real.mcap"
    target.write_bytes(b"linked data")
    if kind == "device":
        out = _device(tmp_path)
    elif kind == "fifo":
        out = tmp_path / "fifo"
        os.mkfifo(out)
    elif kind == "symlink":
        out = tmp_path / "link.mcap"
        out.symlink_to(target)
    else:
        out = tmp_path / "dlink"
        out.symlink_to(tmp_path)
    before = os.lstat(out)
    with pytest.raises(BadInput, match="not a regular file|symbolic link"):
        LogWriter(out, force=True)
    from cbtools.stage import run_stage

    with pytest.raises(BadInput, match="not a regular file|symbolic link"):
        run_stage("filter", [STANDARD], out, {}, force=True)
    with pytest.raises(BadInput, match="not a regular file|symbolic link"):
        AtomicFile(out, force=True)
    after = os.lstat(out)
    assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)
    assert target.read_bytes() == b"linked data"
    assert not partials(out)


def test_cli_refuses_dev_full_and_symlink_outputs(tmp_path):
    dev = _device(tmp_path)
    r = run_cli("filter", STANDARD, "-o", dev, "--force")
    _one_line_exit_2(r, str(dev), "not a regular file")
    assert stat.S_ISCHR(os.lstat(dev).st_mode)
    target = tmp_path / "t.csv"
    target.write_text("mine\n")
    link = tmp_path / "l.csv"
    link.symlink_to(target)
    r = run_cli("export", STANDARD, "-t", "/joint_states", "-f", "csv", "-o", link, "--force")
    _one_line_exit_2(r, str(link), "symbolic link")
    assert target.read_text() == "mine\n" and link.is_symlink()
    r = run_cli("view", STANDARD, "--save", dev, "--force")
    _one_line_exit_2(r, str(dev), "not a regular file")
    assert stat.S_ISCHR(os.lstat(dev).st_mode)


def test_stale_partial_of_a_dead_writer_is_removed_live_one_kept(tmp_path):
    out = tmp_path / "o.mcap"
    stale = tmp_path / ("o.mcap." + "ab" * 8 + ".partial")
    stale.write_bytes(b"half a log from a killed run")
    live = LogWriter(out)  # removes the dead writer's file, then holds its own lock
    assert not stale.exists() and partials(out) == [live.partial]
    assert remove_stale_partials(out) == []  # a live writer's file is never taken
    stale.write_bytes(b"another leftover")
    assert remove_stale_partials(out) == [stale]
    assert partials(out) == [live.partial]
    live.abort()
    assert partials(out) == [] and not out.exists()


def test_killed_stage_then_rerun_succeeds(tmp_path):
    """kill -9 in the middle of writing; the rerun neither trips on nor keeps the leftover."""
    out = tmp_path / "demos.mcap"
    exe = Path(sys.executable).parent / "cbtools"
    proc = subprocess.Popen([str(exe), "collect-demos", "-o", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while not partials(out) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        assert partials(out), "collect-demos never started writing (or finished too fast)"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists() and len(partials(out)) == 1  # what a dead writer leaves
    r = run_cli("collect-demos", "-o", out, "--per-target", "1", "--samples-max", "2000")
    assert r.returncode == 0, r.stderr
    with LogReader(out) as reader:
        assert len(reader.topics("/demos/*")) >= 3
    assert partials(out) == []
