"""`cbtools view` without --save, as a user on a machine without a display runs it (the real
executable, PATH without the virtual environment): it serves the web viewer on 127.0.0.1,
prints its URL, and never shows a traceback; --web does the same anywhere."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from cbtools.view import viewer

ROOT = Path(__file__).resolve().parents[2]
LOG = ROOT / "fixtures" / "align" / "input.mcap"
EXE = Path(sys.executable).parent / "cbtools"


def _headless_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    venv_bin = str(Path(sys.executable).parent)
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if p and Path(p).resolve() != Path(venv_bin).resolve()) or "/usr/bin:/bin"
    return {**env, **extra}


def _serve(tmp_path, *args: str) -> tuple[str, str]:
    """Run `cbtools view LOG ARGS` headless; once it prints the URL, fetch the page, then stop
    it. (page, everything it printed)."""
    port = viewer.free_port()
    err = tmp_path / "stderr.txt"
    with open(err, "wb") as f:
        proc = subprocess.Popen([str(EXE), "view", str(LOG), "--web-port", str(port), *args],
                                stdout=f, stderr=subprocess.STDOUT, cwd=tmp_path,
                                env=_headless_env(CBTOOLS_VIEW_SERVE_S="120"))
        try:
            deadline = time.monotonic() + 90
            while "serving for" not in err.read_text(errors="replace"):
                assert proc.poll() is None, err.read_text(errors="replace")
                assert time.monotonic() < deadline, err.read_text(errors="replace")
                time.sleep(0.2)
            text = err.read_text()
            url = next(w for w in text.split() if w.startswith("http://"))
            assert url.startswith(f"http://127.0.0.1:{port}/?url=rerun%2Bhttp"), text
            with urllib.request.urlopen(url, timeout=10) as r:
                page = r.read().decode(errors="replace")
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return page, err.read_text(errors="replace")


def test_headless_view_serves_the_web_viewer(tmp_path):
    page, text = _serve(tmp_path)
    assert "<html" in page.lower()
    assert "Traceback" not in text and "Failed to find Rerun Viewer" not in text, text
    assert "no display" in text and "--save" in text, text


def test_web_flag_serves_the_web_viewer(tmp_path):
    page, text = _serve(tmp_path, "--web")
    assert "<html" in page.lower()
    assert "Traceback" not in text, text
    assert "no display" not in text, text       # asked for: no reason given


def test_serve_seconds_ends_it_cleanly(tmp_path):
    r = subprocess.run([str(EXE), "view", str(LOG), "--web", "--web-port", str(viewer.free_port())],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120,
                       env=_headless_env(CBTOOLS_VIEW_SERVE_S="0"))
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "http://127.0.0.1:" in r.stderr, r.stderr


def test_web_and_save_together_is_refused(tmp_path):
    r = subprocess.run([str(EXE), "view", str(LOG), "--web", "--save", str(tmp_path / "x.rrd")],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120, env=_headless_env())
    assert r.returncode == 2 and "Traceback" not in r.stderr and "--web" in r.stderr, r.stderr
    assert not (tmp_path / "x.rrd").exists()


def test_the_viewer_of_the_installed_sdk_is_found_without_path(monkeypatch):
    pytest.importorskip("rerun_cli")
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.delenv("RERUN_CLI_PATH", raising=False)
    exe = viewer.native_viewer()
    assert exe is not None and os.access(exe, os.X_OK)


@pytest.mark.parametrize("env,headless", [({}, True), ({"DISPLAY": ":0"}, False),
                                          ({"WAYLAND_DISPLAY": "wayland-0"}, False)])
def test_display_detection(monkeypatch, env, headless):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    monkeypatch.setattr(sys, "platform", "linux")
    assert (viewer.no_display_reason() is not None) == headless


def test_a_viewer_that_exits_at_start_falls_back_with_its_reason(tmp_path):
    fake = tmp_path / "rerun"
    fake.write_text("#!/bin/sh\necho 'Error: winit EventLoopError: Failed to open connection to X server' >&2\n"
                    "exit 1\n")
    fake.chmod(0o755)
    why = viewer.spawn_native(None, str(fake), port=viewer.free_port(), start_s=10)
    assert why is not None and "Failed to open connection to X server" in why
