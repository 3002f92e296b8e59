"""The config of occlude; field names are the CLI flags and pipeline keys."""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose.checks import check_count, check_range


@dataclass(frozen=True)
class OccludeConfig:
    points: int = 16
    """Protocol points per repeat (§2.6.3 uses 16; the phases scale with it)."""
    margin: float = 0.15
    """Margin added around the bucket on each side, as a fraction of its box size."""

    def __post_init__(self) -> None:
        if isinstance(self.points, int) and self.points < 4:
            raise BadInput(f"--points {self.points}: the protocol needs at least 4 points")
        check_count("--points", self.points, 4, C.MAX_PROTOCOL_POINTS, what="protocol points per repeat")
        check_range("--margin", self.margin, 0.0, 2.0, what="the margin (fraction of the box)")
