"""Where `cbtools view` shows a recording when it is not saved: the native Rerun viewer of the
installed rerun-sdk (found next to the package, not on PATH), or, with `--web` or on a
machine without a display, Rerun's web viewer served from this process on 127.0.0.1, its URL
printed, until Ctrl-C.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import socket
import sys
import time
import urllib.parse
from dataclasses import dataclass
from pathlib import Path

from cbtools.errors import CbtoolsError

WEB_PORT = 9090
"""The web viewer's port when free (Rerun's default), else any free one."""
ENV_SERVE_S = "CBTOOLS_VIEW_SERVE_S"
"""Seconds to serve the web viewer before exiting (tests); unset: until Ctrl-C."""
BIND_IP = "127.0.0.1"


def say(text: str) -> None:
    print(f"cbtools view: {text}", file=sys.stderr, flush=True)


def native_viewer() -> str | None:
    """The Rerun viewer executable of the installed rerun-sdk: $RERUN_CLI_PATH, the binary of
    its `rerun_cli` package, the `rerun` next to this Python, else a `rerun` on PATH."""
    exe = ".exe" if sys.platform.startswith("win") else ""
    candidates = []
    if os.environ.get("RERUN_CLI_PATH"):
        candidates.append(Path(os.environ["RERUN_CLI_PATH"]))
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin:
        pkg = Path(spec.origin).parent
        if sys.platform == "darwin":
            candidates.append(pkg / "Rerun.app" / "Contents" / "MacOS" / "Rerun")
        candidates.append(pkg / f"rerun{exe}")
    scripts = Path(sys.executable).parent
    candidates += [scripts / f"rerun{exe}", Path(sys.prefix) / ("Scripts" if exe else "bin") / f"rerun{exe}"]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    return shutil.which("rerun")


def no_display_reason() -> str | None:
    """Why no window can open here (Linux and the BSDs without DISPLAY or WAYLAND_DISPLAY);
    None where one can (macOS, Windows, a desktop session)."""
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return None
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    return "no display (DISPLAY and WAYLAND_DISPLAY are unset)"


@dataclass
class Served:
    """The web viewer serving a recording: open `url` in a browser."""

    url: str
    web_port: int
    grpc_uri: str


def open_viewer(rec, *, web: bool = False, web_port: int | None = None) -> Served | None:
    """Send `rec` to a viewer: the native one (None) unless `web`, no display or no viewer
    executable, then the web viewer (its URL printed)."""
    reason = None if not web else "--web"
    if reason is None:
        reason = no_display_reason()
    exe = native_viewer() if reason is None else None
    if reason is None and exe is None:
        reason = "the Rerun viewer executable of rerun-sdk is missing"
    if reason is None:
        reason = spawn_native(rec, exe)
        if reason is None:
            return None
    if reason != "--web":
        say(f"{reason}: serving the web viewer instead (or write a file with --save FILE.rrd)")
    return serve_web(rec, web_port)


NATIVE_PORT = 9876
"""Where the native viewer listens (Rerun's default: a viewer already open there is reused)."""
START_S = 15.0


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex((BIND_IP, port)) == 0


def spawn_native(rec, exe: str, port: int = NATIVE_PORT, start_s: float = START_S) -> str | None:
    """Start the viewer `exe` (detached; a viewer already listening on `port` is reused) and
    connect `rec` to it; None, or why it did not start (it exited: no usable display)."""
    import tempfile

    if not _listening(port):
        with tempfile.TemporaryFile() as out:  # what it says: read if it fails to start
            why = _start(exe, port, start_s, out)
        if why is not None:
            return why
    rec.connect_grpc(f"rerun+http://{BIND_IP}:{port}/relay")
    return None


def _start(exe: str, port: int, start_s: float, out) -> str | None:
    import subprocess

    try:
        proc = subprocess.Popen([exe, "--port", str(port), "--memory-limit", "75%"],
                                stdin=subprocess.DEVNULL, stdout=out, stderr=out,
                                env={**os.environ, "RERUN_APP_ONLY": "true"}, start_new_session=True)
    except OSError as exc:
        return f"the Rerun viewer {exe} did not start ({exc.strerror or exc})"
    end = time.monotonic() + start_s
    while not _listening(port):
        if proc.poll() is not None:
            out.seek(0)
            lines = [ln.strip() for ln in out.read().decode(errors="replace").splitlines()
                     if "error" in ln.lower() or "failed" in ln.lower()]
            why = lines[-1].rsplit(": ", 1)[-1][-160:] if lines else f"exit status {proc.returncode}"
            return f"the Rerun viewer exited at start ({why})"
        if time.monotonic() > end:
            proc.kill()
            return f"the Rerun viewer did not listen on port {port} within {start_s:g} s"
        time.sleep(0.1)
    return None


def free_port() -> int:
    """A port on BIND_IP that nothing listens on now (the OS's pick)."""
    with socket.socket() as s:
        s.bind((BIND_IP, 0))
        return s.getsockname()[1]


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind((BIND_IP, port))
        except OSError:
            return False
    return True


def serve_web(rec, web_port: int | None = None, tries: int = 5) -> Served:
    """A Rerun relay for `rec` and the web viewer, both on 127.0.0.1; CbtoolsError (one
    sentence) when they cannot be served."""
    import rerun as rr

    try:
        grpc_uri = rec.serve_relay(bind_ip=BIND_IP, server_memory_limit="25%")
    except Exception as exc:  # noqa: BLE001
        raise CbtoolsError(f"cannot serve the recording ({exc}); write a file with --save FILE.rrd "
                           "and open it with `rerun FILE.rrd`") from None
    port = web_port if web_port else (WEB_PORT if _port_free(WEB_PORT) else free_port())
    for attempt in range(tries):
        try:
            rr.serve_web_viewer(bind_ip=BIND_IP, web_port=port, open_browser=False, connect_to=grpc_uri)
            break
        except Exception as exc:  # noqa: BLE001 - the port was taken meanwhile: another one
            if web_port or attempt == tries - 1:
                raise CbtoolsError(f"cannot serve the web viewer on {BIND_IP}:{port} ({exc}); "
                                   "choose another --web-port, or write a file with --save FILE.rrd") from None
            port = free_port()
    url = f"http://{BIND_IP}:{port}/?url={urllib.parse.quote(grpc_uri, safe='')}"
    grpc_port = urllib.parse.urlsplit(grpc_uri.replace("rerun+", "", 1)).port
    say(f"web viewer at {url}")
    say(f"from another machine: ssh -L {port}:{BIND_IP}:{port} -L {grpc_port}:{BIND_IP}:{grpc_port} "
        "THIS-HOST, then open the same URL")
    return Served(url, port, grpc_uri)


def serve_seconds() -> float | None:
    """$CBTOOLS_VIEW_SERVE_S as seconds, else None (until Ctrl-C)."""
    try:
        value = float(os.environ.get(ENV_SERVE_S, ""))
    except ValueError:
        return None
    return value if value >= 0 else None


def serve_until_stopped(served: Served, seconds: float | None = None) -> None:
    """Keep this process (and so the servers) up until Ctrl-C, or `seconds`."""
    seconds = serve_seconds() if seconds is None else seconds
    say("serving; press Ctrl-C to stop" if seconds is None else f"serving for {seconds:g} s")
    end = None if seconds is None else time.monotonic() + seconds
    try:
        while end is None or time.monotonic() < end:
            time.sleep(0.2 if end is None else max(0.0, min(0.2, end - time.monotonic())))
    except KeyboardInterrupt:
        say("stopped")
