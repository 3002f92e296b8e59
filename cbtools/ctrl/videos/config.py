"""The configs of render-demos and make-scenes (§3.4.3, Fig 3.22): one frozen dataclass per
stage, light (no torch at import).

Field name = CLI flag = pipeline key; the string under a field is its help. Checks that need
more than a range raise ValueError in ``__post_init__`` (exit 2, one sentence).
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.ctrl.checks import MAX_SCENES, parse_views
from cbtools.params import param

CELLS = ("realistic", "simple")
MAX_SIZE = 256


@dataclass(frozen=True)
class RenderDemosConfig:
    views: str = param("iso,bottom", help="Camera viewpoints to render (Fig 3.22): iso, bottom.")
    size: int = param(48, min=16, max=MAX_SIZE, help="Side of the square frames, px (§3.4.3: 48).")
    frames: int = param(25, min=2, max=500,
                        help="Frames per video, evenly timed from the first to the last sample "
                             "of the demonstration (the reference code: 25, every second of 50).")
    scenes: int = param(0, min=0, max=MAX_SCENES,
                        help="Also render this many demonstrations of the scripted expert in "
                             "random scenes (random start, random target cell outside the "
                             "phase-2 cells); the seed used 1,500 simulated videos.")
    cell: str = param("realistic", choices=CELLS,
                      help="Cell model the videos show and the expert demonstrates in.")
    topic: str = param("/demos/*/ee_pose", help="Glob of the demonstration topics in the input log.")

    def __post_init__(self):
        parse_views(self.views)


@dataclass(frozen=True)
class MakeScenesConfig:
    phase: int = param(1, min=0, max=2,
                       help="1: starts near the demonstrated ones, the three demonstrated cells; "
                            "2: new starts and the ten never-demonstrated cells (the GCOT protocol); "
                            "0: training scenes for the learner (random starts and cells, never a "
                            "phase-2 cell, as render-demos --scenes).")
    n: int = param(15, min=1, max=MAX_SCENES, help="Scenes to make (cycling over the phase's cells).")
    views: str = param("iso,bottom", help="Camera viewpoints of the first frames: iso, bottom.")
    size: int = param(48, min=16, max=MAX_SIZE, help="Side of the square frames, px.")
    cell: str = param("realistic", choices=CELLS, help="Cell model of the scenes.")

    def __post_init__(self):
        parse_views(self.views)
