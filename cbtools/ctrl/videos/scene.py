"""Scenes of the visual LfD method (CTRL, §3.4): where the gripped tile starts and which grid cell
it is installed in, as the CtrlScene message, and the samplers of render-demos and make-scenes.

Positions are the tile centre's, m, world frame (z up; the grid at ceiling.GRID_Z = 2.2 m);
cells are grid indices (ix, iy), centre (0.6 ix, 0.6 iy) m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cbtools.log import stamp
from cbtools.sim import ceiling as C

PHASES = (0, 1, 2)
"""0: a demonstration's scene; 1: a start near the demonstrated ones in a demonstrated cell;
2: a new start and a never-demonstrated cell (the GCOT protocol)."""

TRAIN_CELLS: tuple[tuple[int, int], ...] = ((1, -1), (1, 0), (1, 1), (2, -1), (2, 0), (2, 1), (3, -3))
"""Target cells of the expert's random scenes (render-demos --scenes): the grid cells with x in
1..3, y in -3..3 that are not among ceiling.NEW_TARGETS (held out for phase 2) and that the
tile-only expert (`expert.expert_demo(..., arm=False)`) gets into on both cell models from
near the nominal start. Checked: 3 of 3 seeded tries succeed in each on both models; on the
simple cell (1, 3), (2, 3), (3, 2) and (3, 3) have no collision-free way in (the steep
insertion meets the ducts), and (1, 3), (2, 3), (3, 2) lie under a duct, which hides the
target's green marker from below. The three DEMO_TARGETS are included."""

NEAR_START_STD_M = 0.05
"""random_scenes: std of a start drawn near the nominal start, m per axis."""


@dataclass(frozen=True)
class Scene:
    """One scene: a tile start (3,) m, world and a target cell (ix, iy)."""

    name: str
    phase: int
    start: np.ndarray = field(compare=False)
    target: tuple[int, int]
    cell: str = "realistic"

    def __post_init__(self):
        object.__setattr__(self, "start", np.asarray(self.start, float).reshape(3))
        object.__setattr__(self, "target", (int(self.target[0]), int(self.target[1])))
        if self.phase not in PHASES:
            raise ValueError(f"phase {self.phase} is not one of {PHASES}")
        C.check_cell(self.cell)

    def spec(self) -> C.CellSpec:
        """The site with this scene's target cell."""
        return C.site(self.target, self.cell)

    def start_pose(self) -> np.ndarray:
        """(7,) the tile level at the start."""
        return np.r_[self.start, 0.0, 0.0, 0.0, 1.0]

    def to_msg(self, t_ns: int, views, size: int, source: str) -> dict:
        """The cbtools_msgs/msg/CtrlScene dict; stamp = t_ns (the scene's first frame)."""
        return {"header": {"stamp": stamp(int(t_ns)), "frame_id": "world"},
                "name": self.name, "phase": int(self.phase),
                "start": dict(zip("xyz", map(float, self.start))),
                "target_cell": [int(self.target[0]), int(self.target[1])],
                "cell": self.cell, "source": str(source), "views": [str(v) for v in views],
                "size": int(size)}

    @classmethod
    def from_msg(cls, msg) -> Scene:
        """A decoded CtrlScene (attributes or dict keys) -> Scene; ValueError if it is not one."""
        get = (lambda m, k: m[k]) if isinstance(msg, dict) else getattr
        s = get(msg, "start")
        start = [float(get(s, a)) for a in "xyz"]
        target = [int(v) for v in get(msg, "target_cell")]
        if len(target) != 2:
            raise ValueError(f"target_cell has {len(target)} values, expected 2")
        if not np.all(np.isfinite(start)):
            raise ValueError("the start is not finite")
        return cls(str(get(msg, "name")), int(get(msg, "phase")), np.array(start), tuple(target),
                   str(get(msg, "cell")))


def msg_views(msg) -> tuple[tuple[str, ...], int]:
    """(views, size) recorded in a decoded CtrlScene."""
    get = (lambda m, k: m[k]) if isinstance(msg, dict) else getattr
    return tuple(str(v) for v in get(msg, "views")), int(get(msg, "size"))


def phase_scenes(phase: int, n: int, rng: np.random.Generator, cell: str = "realistic") -> list[Scene]:
    """n target scenes of `phase` for the learner (make-scenes), named s0, s1, ...

    Phase 1 cycles ceiling.DEMO_TARGETS, each start the target's `expert.nominal_start` plus
    N(0, ExpertStyle().start_spread_m) per axis (as the demonstrations); phase 2 cycles the
    ten ceiling.NEW_TARGETS, the starts from `lfd.experiment.experiment.phase2_starts` (one
    per scene); phase 0 (training scenes for the learner) draws like `random_scene`: never a
    phase-2 cell."""
    from cbtools.lfd.demos.expert import ExpertStyle, nominal_start
    from cbtools.lfd.experiment.experiment import phase2_starts

    if phase == 1:
        spread = ExpertStyle().start_spread_m
        out = []
        for k in range(n):
            target = C.DEMO_TARGETS[k % len(C.DEMO_TARGETS)]
            start = nominal_start(C.site(target, cell)) + rng.normal(0.0, spread, 3)
            out.append(Scene(f"s{k}", 1, start, target, cell))
        return out
    if phase == 2:
        targets = C.NEW_TARGETS[:10]
        starts = phase2_starts(n, rng)
        return [Scene(f"s{k}", 2, starts[k], targets[k % len(targets)], cell) for k in range(n)]
    if phase == 0:     # the learner's training scenes: drawn like the expert's random scenes
        from dataclasses import replace

        return [replace(random_scene(k, rng, cell), name=f"s{k}", phase=0) for k in range(n)]
    raise ValueError(f"phase must be 0, 1 or 2, got {phase}")


PHASE2_BOX = (np.array([0.95, -0.9, C.GRID_Z - 0.62]), np.array([1.75, 0.9, C.GRID_Z - 0.48]))
"""The box lfd.experiment.experiment.phase2_starts draws from, m (lo, hi corners; for the
views' coverage test: tests/ctrl/test_render.py checks phase2_starts stays inside it)."""


def random_scene(k: int, rng: np.random.Generator, cell: str = "realistic") -> Scene:
    """One random training scene "expert_<k>": target uniform over TRAIN_CELLS; the start with
    probability 0.5 near the target's nominal start (N(0, NEAR_START_STD_M) per axis), else
    uniform in the phase-2 start box (PHASE2_BOX)."""
    from cbtools.lfd.demos.expert import nominal_start
    from cbtools.lfd.experiment.experiment import phase2_starts

    target = TRAIN_CELLS[int(rng.integers(len(TRAIN_CELLS)))]
    if rng.random() < 0.5:
        start = nominal_start(C.site(target, cell)) + rng.normal(0.0, NEAR_START_STD_M, 3)
    else:
        start = phase2_starts(1, rng)[0]
    return Scene(f"expert_{k}", 0, start, target, cell)


def random_scenes(n: int, rng: np.random.Generator, cell: str = "realistic") -> list[Scene]:
    """n random training scenes (`random_scene`), named expert_0 ... expert_<n-1>."""
    return [random_scene(k, rng, cell) for k in range(n)]
