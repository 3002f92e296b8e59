"""Rerun's web viewer in headless Chromium, driven over the DevTools protocol: screenshots of
recordings as a user opens them (`make screenshots`, the browser test).

Nothing here is needed to view logs; it needs a `chromium` binary (software GL) and the
`websockets` package, and reaches only 127.0.0.1.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

from cbtools.view.viewer import free_port

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--hide-scrollbars", "--mute-audio"]


def find_chromium() -> str | None:
    """The Chromium (or Chrome) binary, CBTOOLS_CHROMIUM first; None where there is none."""
    for name in (os.environ.get("CBTOOLS_CHROMIUM"), "chromium", "chromium-browser",
                 "google-chrome", "google-chrome-stable"):
        if name and (path := shutil.which(name)):
            return path
    return None


def why_no_browser() -> str | None:
    """None where screenshots can be taken, else the reason they cannot."""
    if find_chromium() is None:
        return "no chromium binary (install it with `apt-get install -y chromium`)"
    try:
        import websockets  # noqa: F401
    except ImportError:
        return "the websockets package is not installed"
    return None


def _wait_http(url: str, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError as exc:
            if time.monotonic() > end:
                raise TimeoutError(f"{url} did not answer in {timeout_s:.0f} s") from exc
            time.sleep(0.2)


@contextlib.contextmanager
def _serve_file(path: Path) -> Iterator[str]:
    """`path` over HTTP on a free local port (CORS open: the viewer fetches it from its own
    origin); yields its URL."""
    import functools
    import http.server
    import threading

    class Handler(http.server.SimpleHTTPRequestHandler):
        def end_headers(self):
            self.send_header("Access-Control-Allow-Origin", "*")
            super().end_headers()

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(Handler, directory=str(path.parent)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/{urllib.request.quote(path.name)}"
    finally:
        server.shutdown()
        server.server_close()


@contextlib.contextmanager
def serve_rrd(rrd: Path, timeout_s: float = 30.0) -> Iterator[str]:
    """Rerun's web viewer (`rerun --serve-web`, on free local ports) and the .rrd as a file
    it loads, as a recording opened from disk (not a live stream); yields the page's URL."""
    rerun = Path(sys.executable).with_name("rerun")
    web, grpc = free_port(), free_port()
    proc = subprocess.Popen([str(rerun) if rerun.exists() else "rerun", "--serve-web",
                             "--web-viewer-port", str(web), "--port", str(grpc)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # `rerun` is a wrapper: end its group
    try:
        with _serve_file(Path(rrd).resolve()) as file_url:
            _wait_http(f"http://127.0.0.1:{web}/", timeout_s)
            yield f"http://127.0.0.1:{web}/?url={urllib.request.quote(file_url, safe='')}"
    finally:
        _end(proc)


def _end(proc: subprocess.Popen) -> None:
    """End a process started in its own session, and everything it started."""
    import signal

    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(wait)
            break
        except subprocess.TimeoutExpired:
            continue


class _Cdp:
    def __init__(self, ws):
        self.ws, self.n = ws, 0

    async def call(self, method: str, **params):
        self.n += 1
        me = self.n
        await self.ws.send(json.dumps({"id": me, "method": method, "params": params}))
        while True:
            reply = json.loads(await self.ws.recv())
            if reply.get("id") == me:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})


@contextlib.contextmanager
def chromium(width: int = 1280, height: int = 800, timeout_s: float = 30.0) -> Iterator[str]:
    """Headless Chromium with a fresh profile; yields the DevTools websocket URL of its page."""
    binary = find_chromium()
    if binary is None:
        raise RuntimeError(why_no_browser())
    profile = tempfile.mkdtemp(prefix="cbtools-chromium-")
    proc = subprocess.Popen([binary, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                             f"--window-size={width},{height}", "--remote-debugging-port=0",
                             "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        port_file = Path(profile, "DevToolsActivePort")
        end = time.monotonic() + timeout_s
        while not (port_file.exists() and port_file.read_text().strip()):
            if proc.poll() is not None or time.monotonic() > end:
                raise RuntimeError("chromium did not start its DevTools server")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        _wait_http(f"http://127.0.0.1:{port}/json/version", timeout_s)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
            pages = [t for t in json.load(r) if t.get("type") == "page"]
        yield pages[0]["webSocketDebuggerUrl"]
    finally:
        _end(proc)
        shutil.rmtree(profile, ignore_errors=True)


async def _shoot(ws_url: str, url: str, out: Path, width: int, height: int,
                 settle_s: float, timeout_s: float) -> None:
    import websockets

    async with websockets.connect(ws_url, max_size=None) as ws:
        cdp = _Cdp(ws)
        await cdp.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                       deviceScaleFactor=1, mobile=False)
        await cdp.call("Page.navigate", url=url)
        # Loaded = the page stopped changing: two screenshots settle_s apart, identical,
        # after the viewer's canvas exists. Rerun streams the recording in, then draws.
        import base64

        start, last, shot, still = time.monotonic(), None, "", 0
        await asyncio.sleep(settle_s)
        n = 0
        while True:
            # a mouse move makes the viewer draw a frame, and it takes in data a frame at a
            # time: without one an idle page can look finished while the recording streams in
            n += 1
            for _ in range(3):
                await cdp.call("Input.dispatchMouseEvent", type="mouseMoved",
                               x=width - 2 - (n % 2), y=height // 2)
                await asyncio.sleep(0.3)
            shot = (await cdp.call("Page.captureScreenshot", format="png"))["data"]
            ready = (await cdp.call("Runtime.evaluate", expression=(
                "!!document.querySelector('canvas') && "
                "document.querySelector('canvas').width > 100")))["result"].get("value")
            still = still + 1 if ready and last is not None and _same(shot, last) else 0
            if still >= STILL_SHOTS:  # the recording streams in: unchanged over a while
                break
            if time.monotonic() - start > timeout_s:
                break  # keep what is there: the caller looks at it
            last = shot
            await asyncio.sleep(settle_s)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(base64.b64decode(shot))


STILL_SHOTS = 3
"""Consecutive unchanged screenshots (settle_s apart) that mean the page has loaded."""


def _same(a: str, b: str, tol: float = 0.002) -> bool:
    """Two base64 PNGs differ in under `tol` of their pixels (a cursor blinks)."""
    import base64
    import io

    import numpy as np
    from PIL import Image

    x, y = (np.asarray(Image.open(io.BytesIO(base64.b64decode(v))).convert("RGB")) for v in (a, b))
    return x.shape == y.shape and float((x != y).any(axis=2).mean()) < tol


def screenshot(rrd: Path, out: Path, *, width: int = 1280, height: int = 800,
               settle_s: float = 3.0, timeout_s: float = 150.0) -> Path:
    """Open `rrd` in Rerun's web viewer in headless Chromium, wait until it has loaded and
    stopped changing, and write a PNG of the page to `out`."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():  # a TERM still cleans up
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    with serve_rrd(rrd) as url, chromium(width, height) as ws_url:
        asyncio.run(_shoot(ws_url, url, out, width, height, settle_s, timeout_s))
    return out
