"""The config of score-pose (issue 12, §2.6); light: no numpy/torch at import."""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.errors import BadInput
from cbtools.params import param

SPLITS = ("auto", "test", "train", "all")


@dataclass(frozen=True)
class ScorePoseConfig:
    split: str = param("auto", choices=SPLITS,
                       help="Frames Tables 2.3-2.6 score: test (is_validation true), train, all, "
                            "or auto = test where the truth has test frames, else all. The "
                            "occlusion protocol (Fig 2.21/2.22/2.25) always scores all its points.")
    alpha: float = param(0.5, min=0.0, max=10.0, min_exclusive=True,
                         help="PCKb threshold: this times the true bucket length in the image.")

    def __post_init__(self) -> None:
        if self.split not in SPLITS:
            raise BadInput(f"--split '{self.split}': expected one of {', '.join(SPLITS)}")
