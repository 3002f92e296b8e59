"""`cbtools view`: one helper owns where the recording goes (viewer or .rrd file)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Sequence
from pathlib import Path

from cbtools.log import LogReader
from cbtools.view.registry import TIMELINE, applies, blueprint_for, finishers_for, load_renderers, reset_state


def view_logs(paths: Sequence[Path], save: Path | None = None, *,
              application_id: str = "cbtools", play_s: float | None = None, web: bool = False,
              web_port: int | None = None, serve_s: float | None = None) -> Path | None:
    """Standard channels through Rerun's MCAP loader, cbtools types through the renderers.

    Returns the .rrd path when saving; otherwise spawns (or connects to) the native viewer,
    or, with `web` or without a display, serves the web viewer on 127.0.0.1 (its URL printed)
    until Ctrl-C or `serve_s` seconds (cbtools.view.viewer). Opened, the recording plays
    through in about `play_s` seconds (PLAY_S by default).
    """
    import rerun as rr

    from cbtools.view import viewer

    renderers = load_renderers()
    readers: list[LogReader] = []
    try:  # validate every input before any output: Rerun's MCAP loader must never see a
        for p in paths:  # damaged chunk (it spins forever on one, and so does exit)
            reader = LogReader(p)
            readers.append(reader)
            reader.validate()  # chunks, and every schema (it would expand them without bound)
            for c in reader.channels():
                reader.codec(c.id)
    except BaseException:
        for r in readers:
            r.close()
        raise
    staged = contextlib.nullcontext(None)
    if save is not None:  # rerun opens the file itself: a path in a private folder, then
        from cbtools.log.atomic import staged_path  # published by the atomic-output rules

        staged = staged_path(save, force=os.path.lexists(save))
    try:
        with staged as tmp:
            rec = rr.RecordingStream(application_id)
            served = None
            if tmp is not None:
                rec.save(tmp)
            else:
                served = viewer.open_viewer(rec, web=web, web_port=web_port)
            # The layout first (a viewer applies it as the recording opens): made from what a
            # dry pass over the first messages of each drawn topic would draw.
            reset_state()
            dry = _DryProxy(rr)
            for reader in readers:
                _draw(reader, renderers, dry, sample=DRY_SAMPLE)
            reset_state()
            send_blueprint(rec, readers, dry.entities, PLAY_S if play_s is None else play_s)
            proxy = rr_proxy(rr, rec)
            for reader in readers:
                rec.log_file_from_path(reader.path)
                _draw(reader, renderers, proxy)
            reset_state()
            try:
                rec.flush()
            except RuntimeError as exc:  # the viewer went away (closed, or died) mid-recording
                if tmp is not None:
                    raise
                from cbtools.errors import CbtoolsError

                first = (str(exc).strip().splitlines() or [""])[0]
                raise CbtoolsError(f"the Rerun viewer stopped taking the recording ({first}); "
                                   "try --web, or --save FILE.rrd") from None
            if tmp is not None:
                rec.disconnect()
            if served is not None:
                viewer.serve_until_stopped(served, serve_s)
        return save
    except BaseException as exc:
        _exit_if_stuck(exc)
        raise
    finally:
        for r in readers:
            r.close()


_EXIT_CODE: list[int] = []


def _exit_if_stuck(exc: BaseException, grace_s: float = 20.0) -> None:
    """Once a recording was started, Rerun flushes it when the process exits; should its
    loader be stuck on something, that flush never returns (it does on a corrupt chunk,
    which `validate` keeps from it). So after a failure, exiting is given grace_s: an exit
    hook (it runs before Rerun's, registered later) starts a daemon thread that ends the
    process with the exit code it was about to have if it is still there by then."""
    import atexit

    from cbtools.errors import CbtoolsError

    code = exc.exit_code if isinstance(exc, CbtoolsError) else \
        130 if isinstance(exc, KeyboardInterrupt) else 1
    if not _EXIT_CODE:
        atexit.register(_arm_watchdog, grace_s)
        _EXIT_CODE.append(code)
    _EXIT_CODE[0] = code


def _arm_watchdog(grace_s: float) -> None:
    import sys
    import threading
    import time

    def watchdog() -> None:
        time.sleep(grace_s)
        try:
            sys.stderr.flush()
        finally:
            os._exit(_EXIT_CODE[0])

    threading.Thread(target=watchdog, name="cbtools-view-exit", daemon=True).start()


DRY_SAMPLE = 64
"""Messages per drawn topic the layout is planned from."""


def _draw(reader: LogReader, renderers, proxy, sample: int | None = None) -> None:
    """The renderers over a log's messages (on the loader's timeline, at each message's log
    time), then their finishers; `sample`: only the first messages of each topic."""
    per_topic = {c.topic: [fn for fn in renderers.get(c.schema, []) if applies(fn, c.topic)]
                 for c in reader.channels()}
    custom = [c for c in reader.channels() if per_topic[c.topic]]
    if not custom:
        return
    if sample is None:
        streams = [reader.messages([c.topic for c in custom])]
    else:
        import itertools

        streams = [itertools.islice(reader.messages([c.topic]), sample) for c in custom]
    for stream in streams:
        for m in stream:
            proxy.at(m.log_time_ns)  # the loader's timeline and clock: drawings meet images
            for fn in per_topic[m.topic]:
                fn(proxy, m.topic.rstrip("/") or "/", m.msg, m.log_time_ns)
    for c in custom:
        for fn in finishers_for(c.schema):
            fn(proxy, c.topic.rstrip("/") or "/")


def send_blueprint(rec, readers: Sequence[LogReader], drawn: set[str], play_s: float) -> None:
    """The layout of the study the logs belong to (their stages, else what they hold), made
    from the paths that hold data: the topics (Rerun's loader) and what cbtools drew."""
    stages = [(r.provenance() or {}).get("stage") for r in readers]
    paths = sorted({t.rstrip("/") or "/" for r in readers for t in r.topics()} | drawn)
    make_blueprint = blueprint_for(stages, paths)
    if make_blueprint is not None:
        import rerun.blueprint as rrb

        bp = make_blueprint(rrb, paths)
        # opened, the recording plays once through in about PLAY_S, then rests on its end
        span = [t for r in readers for t in r.time_span() if t is not None]
        speed = max(1.0, (max(span) - min(span)) * 1e-9 / max(play_s, 1e-6)) if span else 1.0
        bp.time_panel = rrb.TimePanel(timeline=TIMELINE, state="collapsed",
                                      playback_speed=float(f"{speed:.3g}"))
        rec.send_blueprint(bp, make_active=True, make_default=True)


PLAY_S = 5.0


class rr_proxy:
    """The rerun module bound to one recording, handed to renderers: `rr.log`,
    `rr.send_columns`, `rr.set_time`, ... all go to the recording being written.
    `entities` collects the paths drawn (for the blueprint); `now_ns` is the log time of the
    message being drawn, and `at(ns)` moves the loader's timeline (a finisher's growing path)."""

    def __init__(self, module, rec):
        self._module, self._rec = module, rec
        self.entities: set[str] = set()
        self.now_ns = 0

    def log(self, *args, **kwargs):
        if args and isinstance(args[0], str):
            self.entities.add(args[0].rstrip("/") or "/")
        return self._rec.log(*args, **kwargs)

    def at(self, log_time_ns: int) -> None:
        import numpy as np

        self.now_ns = int(log_time_ns)
        self._rec.set_time(TIMELINE, timestamp=np.datetime64(int(log_time_ns), "ns"))

    def set_time(self, *args, **kwargs):
        return self._rec.set_time(*args, **kwargs)

    def send_columns(self, *args, **kwargs):
        if args and isinstance(args[0], str):
            self.entities.add(args[0].rstrip("/") or "/")
        return self._module.send_columns(*args, recording=self._rec, **kwargs)

    def __getattr__(self, name):
        return getattr(self._module, name)


class _DryProxy(rr_proxy):
    """Draws nothing: notes the entity paths a renderer would draw (archetypes are still
    built, so a renderer runs as it will)."""

    def __init__(self, module):
        super().__init__(module, None)

    def log(self, *args, **kwargs):
        if args and isinstance(args[0], str):
            self.entities.add(args[0].rstrip("/") or "/")

    def send_columns(self, *args, **kwargs):
        if args and isinstance(args[0], str):
            self.entities.add(args[0].rstrip("/") or "/")

    def set_time(self, *args, **kwargs):
        pass

    def at(self, log_time_ns: int) -> None:
        self.now_ns = int(log_time_ns)
