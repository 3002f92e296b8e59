"""Range checks of the pose configs and decoded messages, and the input count of a stage:
one wording for every refusal."""

from __future__ import annotations

import math

from cbtools.errors import BadInput
from cbtools.params import range_text


def is_number(value) -> bool:
    """A finite real number (bools are not numbers here; numpy scalars are)."""
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    try:
        return math.isfinite(value)
    except TypeError:
        return False


def in_range(value, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
             hi_open: bool = False) -> bool:
    """A finite number inside [lo, hi] (``lo_open``/``hi_open``: that end excluded)."""
    if not is_number(value):
        return False
    if lo is not None and (value <= lo if lo_open else value < lo):
        return False
    return hi is None or (value < hi if hi_open else value <= hi)


def check_range(flag: str, value, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False, what: str = "") -> None:
    """BadInput '--flag VALUE: WHAT must be in [lo, hi]' unless in_range."""
    if not in_range(value, lo, hi, lo_open, hi_open):
        raise BadInput(f"{flag} {value!r}: {what + ' ' if what else ''}must be "
                       f"{range_text(lo, hi, lo_open, hi_open)}")


def check_count(flag: str, value, lo: int, hi: int | None = None, what: str = "") -> None:
    """BadInput unless value is an integer in [lo, hi] (hi None: no upper end)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < lo or \
            (hi is not None and value > hi):
        span = f"in [{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise BadInput(f"{flag} {value!r}: {what + ' ' if what else ''}must be an integer {span}")


def human_bytes(n: float) -> str:
    """1536 -> '1.5 KiB'."""
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"


def one_input(ctx, what: str):
    """The one input path of a stage that takes one (ctx: its StageContext); BadInput otherwise."""
    if len(ctx.inputs) != 1:
        raise BadInput(f"{ctx.spec.name} takes one {what}, got {len(ctx.inputs)}")
    return ctx.inputs[0]
