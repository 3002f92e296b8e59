"""The config of annotate; field names are the CLI flags and pipeline keys."""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.pose.checks import check_range


@dataclass(frozen=True)
class AnnotateConfig:
    val_fraction: float = 0.2
    """Fraction of runs (camera poses) in the validation split (the paper: 500 of 2,500)."""
    passthrough: bool = True
    """Copy every input message into the output, so one log holds images and labels."""

    def __post_init__(self) -> None:
        check_range("--val-fraction", self.val_fraction, 0.0, 1.0, hi_open=True,
                    what="the validation fraction")
