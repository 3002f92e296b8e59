"""collect-demos' config: a frozen dataclass, its fields the stage's parameters.

Field name = pipeline key = CLI flag; annotation = type; default = default; the string under a
field = its help (cbtools/cli_stage.py derives the command from it).
Only numpy and light cbtools modules are imported here, so building the CLI stays instant.
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.lfd import checks as K
from cbtools.params import param
from cbtools.sim import ceiling as C


@dataclass(frozen=True)
class CollectConfig:
    targets: str = ";".join(f"{a},{b}" for a, b in C.DEMO_TARGETS)
    """Target cells IX,IY separated by ';' (cell centre = 0.6 m x index)."""
    per_target: int = 4
    """Demonstrations per target cell."""
    pos_noise_mm: float = 3.0
    """Std of the expert's smooth positional tremor, mm."""
    rot_noise_deg: float = 1.5
    """Std of the expert's smooth orientation tremor, deg."""
    samples_min: int = 2000
    """Fewest samples recorded in one demonstration."""
    samples_max: int = 6000
    """Most samples recorded in one demonstration."""
    ducts: bool = True
    """Place the site's ducts in the plenum."""
    start: str = ""
    """X,Y,Z tile start (m, world) for every demonstration; empty: near each cell's nominal start."""
    cell: str = param("realistic", choices=C.CELLS,
                      help="Cell model: realistic (T-bar webs, the demonstrator's orientation drifting "
                           "ceiling.ROT_DRIFT_DEG) or simple (flanges only, tremor only).")

    def __post_init__(self):
        cells = K.parse_cells(self.targets)
        K.number("per_target", self.per_target, 1, K.MAX_DEMOS, integer=True, why="MAX_DEMOS")
        if len(cells) * self.per_target > K.MAX_DEMOS:
            raise ValueError(f"targets x per_target = {len(cells)} x {self.per_target} demonstrations; "
                             f"at most MAX_DEMOS = {K.MAX_DEMOS}")
        K.number("pos_noise_mm", self.pos_noise_mm, 0, 100, unit="mm")
        K.number("rot_noise_deg", self.rot_noise_deg, 0, 45, unit="deg")
        K.number("samples_min", self.samples_min, 2, K.MAX_COLLECT_SAMPLES, integer=True)
        K.number("samples_max", self.samples_max, self.samples_min, K.MAX_COLLECT_SAMPLES, integer=True,
                 why="at least samples_min")
        total = len(cells) * self.per_target * self.samples_max
        if total > K.MAX_COLLECT_SAMPLES:
            raise ValueError(f"targets x per_target x samples_max = {total} samples; at most "
                             f"MAX_COLLECT_SAMPLES = {K.MAX_COLLECT_SAMPLES}")
        if self.start:
            K.start_point(self.start)
