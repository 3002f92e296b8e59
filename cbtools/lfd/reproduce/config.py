"""The configs of reproduce and refine: one frozen dataclass per stage, its fields the stage's parameters.

Field name = pipeline key = CLI flag; annotation = type; default = default; the string under a
field = its help (cbtools/cli_stage.py derives the commands from these).
Only numpy and light cbtools modules are imported here, so building the CLI stays instant.
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.lfd import checks as K
from cbtools.lfd import names as N
from cbtools.params import param
from cbtools.sim import ceiling as C


@dataclass(frozen=True)
class ReproduceConfig:
    start: tuple[float, float, float] | None = None
    """Start x, y, z (m, GC frame); none: a random point of the first cross-section (--seed)."""
    target: tuple[float, float, float] | None = None
    """Target x, y, z (m); given, the demos are translated to end there (Algorithm 3)."""
    method: str = "gco"
    """gc (no orientation constraint), gco1 (insertion point only), gco (all critical)."""
    eta_outside: float = 0.5
    """Similarity ratio used when the start is outside the GC (cases 2 and 3)."""
    coplanar_tol: float = 0.01
    """Distance (m) within which a start outside the GC counts as on its first plane."""
    converge: bool = True
    """Let eta fall to 0 after the insertion point, ending on the target."""

    def __post_init__(self):
        object.__setattr__(self, "start", K.vector(self.start, 3, "start"))
        object.__setattr__(self, "target", K.vector(self.target, 3, "target"))
        K.choice("method", self.method, ("gc", "gco1", "gco"))
        K.number("eta_outside", self.eta_outside, 0, 1)
        K.number("coplanar_tol", self.coplanar_tol, 0, 10, unit="m")


@dataclass(frozen=True)
class RefineConfig:
    cell: tuple[int, int] | None = None
    """Target cell IX,IY of the experiment's ceiling (cbtools.sim.ceiling.site)."""
    cell_file: str = ""
    """JSON scene instead: a CellSpec dict (target, obstacles, ...) or a list of {lo, hi} boxes."""
    demo_topic: str = N.DEMO_GLOB
    """Topic glob of the new demonstration in the second input log (if given)."""
    method: str = "gco"
    """Orientation constraint of the refined trajectory: gc, gco1 or gco."""
    epsilon: float = 0.002
    """RDP tolerance (m) for the new demonstration."""
    margin: float = 0.0
    """Boxes grown by this much (m) in the collision check."""
    cell_model: str = param("realistic", choices=C.CELLS,
                            help="Cell model of --cell: realistic (T-bars with webs) or simple (flanges only).")
    start_spread_m: float = param(0.04, min=0.0, max=1.0,
                                  help="Without a demonstration log: std (m, per axis) of the scripted "
                                       "demonstrator's start about the trajectory's start (Algorithm 4's human "
                                       "starts near the failed start, not on it).")

    def __post_init__(self):
        if self.cell is not None:
            c = K.vector(self.cell, 2, "cell")
            if not all(float(v).is_integer() for v in c):
                raise ValueError(f"cell must be two integers IX,IY, got {self.cell!r}")
            object.__setattr__(self, "cell", (int(c[0]), int(c[1])))
            from cbtools.sim import ceiling as C

            try:
                C.CellSpec(target=self.cell)
            except ValueError as e:
                raise ValueError(f"cell: {e}") from None
        if self.cell is None and not self.cell_file:
            raise ValueError("give the scene: --cell IX,IY or --cell-file scene.json")
        K.text("demo_topic", self.demo_topic)
        K.choice("method", self.method, ("gc", "gco1", "gco"))
        K.number("epsilon", self.epsilon, 0, 10, unit="m")
        K.number("margin", self.margin, 0, 1, unit="m")
