"""Progress on stderr, the one implementation behind `StageContext.progress`, the shard bar of
`Executor.map` and the runner's stage lines.

On a terminal: a live rich bar naming the stage and the work ("lfd-experiment: trials"), with
an ETA from the measured rate, left as one line when done. Not on a terminal (a log file,
CI): a plain line at most every INTERVAL_S seconds ($CBTOOLS_PROGRESS_S overrides it) and,
for a task that printed one, a last one at the end, such as

    lfd-experiment: trials 40/250 (16%), 2.1/s, ETA 1m40s

The rate is the work completed over the time since the task started (not a short window), so
work that finishes in bursts (shards coming back from a pool) gives an honest ETA. A postfix
(the current loss of a training loop) comes from `set_postfix(...)` or a `postfix` callable
read whenever a line is drawn.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TextIO

INTERVAL_S = 30.0
"""Seconds between two plain progress lines (not on a terminal)."""
ENV_INTERVAL = "CBTOOLS_PROGRESS_S"


def interval_s() -> float:
    """INTERVAL_S, or $CBTOOLS_PROGRESS_S when it holds a non-negative number."""
    try:
        value = float(os.environ.get(ENV_INTERVAL, ""))
    except ValueError:
        return INTERVAL_S
    return value if math.isfinite(value) and value >= 0 else INTERVAL_S


def fmt_duration(seconds: float) -> str:
    """'0.04s', '4.2s', '45s', '1m40s', '2h05m' (a rounded whole for long times)."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    if seconds < 1:
        return f"{seconds:.2f}s"
    if seconds < 10:
        return f"{seconds:.1f}s"
    s = round(seconds)
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"


def fmt_rate(rate: float, unit: str = "") -> str:
    """Per second when at least one a second ('2.1/s'), else the time one takes ('48s/epoch')."""
    if not math.isfinite(rate) or rate <= 0:
        return ""
    if rate >= 100:
        return f"{rate:.0f}/s"
    if rate >= 1:
        return f"{rate:.3g}/s"
    return f"{fmt_duration(1 / rate)}/{unit or 'it'}"


def fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def label(stage: str, description: str = "", unit: str = "") -> str:
    """'stage: what', what being the description (without a leading 'stage:' of its own) or
    the plural unit: ('train-2d', 'train-2d', 'epoch') -> 'train-2d: epochs'."""
    d = (description or "").strip()
    if stage and (d == stage or d.startswith(f"{stage}:")):
        d = d[len(stage) + 1:].strip()
    what = d or (f"{unit}s" if unit else "")
    if not stage:
        return what or "progress"
    return f"{stage}: {what}" if what else stage


def stderr_is_terminal() -> bool:
    from rich.console import Console

    return Console(stderr=True).is_terminal


class Progress:
    """One task's progress on `stream` (stderr): `update(n)` as work completes, `close()`."""

    def __init__(self, name: str, total: int | None = None, *, unit: str = "", quiet: bool = False,
                 postfix: Callable[[], Any] | None = None, stream: TextIO | None = None,
                 terminal: bool | None = None, clock: Callable[[], float] = time.monotonic,
                 interval: float | None = None):
        self.name, self.unit, self.quiet = name, unit, quiet
        self.total = total if total is None or total >= 0 else None
        self.done = 0
        self.clock = clock
        self.start = clock()
        self.interval = interval_s() if interval is None else interval
        self._stream = stream
        self._postfix_fn = postfix
        self._postfix: dict | str = {}
        self._last_line = self.start
        self._printed_done = -1
        self._closed = False
        self._began = False
        self._terminal = terminal
        self._bar = None

    def begin(self) -> None:
        """The work starts: the clock of the rate starts, and on a terminal the bar shows."""
        if self._began:
            return
        self._began = True
        self.start = self._last_line = self.clock()
        if self.quiet:
            return
        terminal = self._terminal
        if terminal is None:
            terminal = self._stream is None and stderr_is_terminal()
        if terminal:
            self._start_bar()

    # -- what is shown ---------------------------------------------------------------------
    def rate(self, now: float | None = None) -> float:
        elapsed = (self.clock() if now is None else now) - self.start
        return self.done / elapsed if elapsed > 0 and self.done > 0 else 0.0

    def eta(self, now: float | None = None) -> float | None:
        """Seconds to go at the measured rate; None without a total or a rate yet."""
        rate = self.rate(now)
        if self.total is None or rate <= 0:
            return None
        return max(0, self.total - self.done) / rate

    def postfix_text(self) -> str:
        pf: Any = self._postfix
        if self._postfix_fn is not None:
            try:
                pf = self._postfix_fn() or pf
            except Exception:  # noqa: BLE001 - a postfix never stops the work
                pf = self._postfix
        if isinstance(pf, dict):
            return ", ".join(f"{k} {fmt_value(v)}" for k, v in pf.items())
        return str(pf or "")

    def stats(self, now: float | None = None, final: bool = False) -> str:
        """'2.1/s, ETA 1m40s, loss 0.12' (at the end: the rate and the time it took)."""
        now = self.clock() if now is None else now
        parts = [fmt_rate(self.rate(now), self.unit)]
        if final:
            parts.append(f"in {fmt_duration(now - self.start)}")
        else:
            eta = self.eta(now)
            parts.append("" if eta is None else f"ETA {fmt_duration(eta)}")
        parts.append(self.postfix_text())
        return ", ".join(p for p in parts if p)

    def count(self) -> str:
        if self.total is None:
            return f"{self.done}"
        pct = 100 * self.done / self.total if self.total else 100.0
        return f"{self.done}/{self.total} ({pct:.0f}%)"

    def line(self, now: float | None = None, final: bool = False) -> str:
        stats = self.stats(now, final)
        return f"{self.name} {self.count()}" + (f", {stats}" if stats else "")

    # -- updates ---------------------------------------------------------------------------
    def set_postfix(self, text: str | None = None, **fields) -> None:
        """What follows the figures: `set_postfix(loss=0.12)` or `set_postfix("text")`."""
        self._postfix = text if text is not None else fields
        if self._bar is not None:
            self._refresh()

    def update(self, n: int = 1) -> None:
        self.begin()
        self.done += n
        self._refresh()

    def _refresh(self) -> None:
        if self.quiet or self._closed or not self._began:
            return
        if self._bar is not None:
            finished = self.total is not None and self.done >= self.total
            self._bar[0].update(self._bar[1], completed=self.done, stats=self.stats(final=finished))
            return
        if self.total is not None and self.done >= self.total:
            return              # all done: the closing line says so
        now = self.clock()
        if now - self._last_line >= self.interval and self.done != self._printed_done:
            self._emit(self.line(now))
            self._last_line, self._printed_done = now, self.done

    def _emit(self, text: str) -> None:
        stream = self._stream or sys.stderr
        print(text, file=stream, flush=True)

    def close(self, completed: bool = True) -> None:
        """The end: the bar goes (its last state stays as a line); not on a terminal, a last
        line says how far it got and how fast, when the task was long enough to print one
        before (a short task says nothing: the runner's stage lines cover it). After an
        error (`completed` false) nothing more is printed: the error is the message."""
        if self._closed:
            return
        self._closed = True
        if self.quiet or not self._began:
            return
        if self._bar is not None:
            self._bar[0].stop()
            self._bar = None
            if completed:
                self._emit(self.line(final=True))
            return
        if completed and self._printed_done >= 0:
            self._emit(self.line(final=True))

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(completed=exc_type is None)

    def _start_bar(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TaskProgressColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as Rich

        columns = [TextColumn("[progress.description]{task.description}"), BarColumn(),
                   MofNCompleteColumn() if self.total is not None else TextColumn("{task.completed}"),
                   TaskProgressColumn(), TimeElapsedColumn(), TextColumn("{task.fields[stats]}")]
        from rich.errors import LiveError

        bar = Rich(*columns, console=Console(stderr=True), transient=True)
        task = bar.add_task(self.name, total=self.total, stats="")
        try:
            bar.start()
        except LiveError:  # another bar is showing (a nested one): plain lines, drawn above it
            return
        self._bar = (bar, task)


class Tracked:
    """An iterable under a Progress: iterate it; `set_postfix(loss=...)` while it runs."""

    def __init__(self, iterable: Iterable, progress: Progress):
        self.iterable, self.progress = iterable, progress

    def __iter__(self) -> Iterator:
        self.progress.begin()
        completed = False
        try:
            for item in self.iterable:
                yield item
                self.progress.update(1)
            completed = True
        finally:
            self.progress.close(completed)

    def set_postfix(self, text: str | None = None, **fields) -> None:
        self.progress.set_postfix(text, **fields)


def total_of(iterable: Iterable, total: int | None) -> int | None:
    if total is not None:
        return total
    try:
        return len(iterable)  # type: ignore[arg-type]
    except TypeError:
        return None


def track(iterable: Iterable, stage: str = "", description: str = "", total: int | None = None, *,
          unit: str = "", quiet: bool = False, postfix: Callable[[], Any] | None = None,
          **kw) -> Tracked:
    """`iterable` with a progress display named 'stage: description' (see the module)."""
    return Tracked(iterable, Progress(label(stage, description, unit), total_of(iterable, total),
                                      unit=unit, quiet=quiet, postfix=postfix, **kw))


def set_postfix(iterable: Iterable, text: str | None = None, **fields) -> None:
    """`iterable.set_postfix(...)` when it is a Tracked one; nothing otherwise (a silent
    `progress` default that hands the iterable back)."""
    fn = getattr(iterable, "set_postfix", None)
    if callable(fn):
        fn(text, **fields)
