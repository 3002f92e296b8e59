"""gc's config: a frozen dataclass, its fields the stage's parameters.

Field name = pipeline key = CLI flag; annotation = type; default = default; the string under a
field = its help (cbtools/cli_stage.py derives the command from it).
Only numpy and light cbtools modules are imported here, so building the CLI stays instant.
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.lfd import checks as K
from cbtools.params import param

ALIGNED_TOPICS = "/aligned/*/ee_pose"


@dataclass(frozen=True)
class GCConfig:
    topic: str = ALIGNED_TOPICS
    """Glob of the aligned demonstration topics."""
    n_angles: int = 64
    """Boundary samples per cross-section."""
    section_window: int = 10
    """Half window (samples) where each demo's crossing of a cross-section is sought."""
    orientation_window: int = 7
    """Half window (samples) of the quaternion average (Eq 3.19) at each cross-section."""
    object_size: tuple[float, float, float] = (0.595, 0.595, 0.01)
    """Carried object's bounding box (m): half its diagonal sets the critical zone (§3.5.3)."""
    plane_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Object axis that is the installation plane's normal when installed."""
    curve_samples: int = 64
    """Samples of each closed cross-section spline."""
    tangent_length: float = 0.05
    """Half window (m of directrix arc) of the tangent's central difference."""
    hull: bool = True
    """Boundary through the demos on the convex hull only (interior ones enclosed; the seed
    threads it through all corresponding points, docs/lfd.md)."""
    insertion: str = param("band", choices=("band", "min"),
                           help="Insertion point: 'band' (minimum-area cross-section where the directrix "
                                "crosses the installation plane) or 'min' (Algorithm 2's global minimum).")

    def __post_init__(self):
        K.text("topic", self.topic)
        object.__setattr__(self, "object_size", K.vector(self.object_size, 3, "object_size"))
        object.__setattr__(self, "plane_axis", K.vector(self.plane_axis, 3, "plane_axis"))
        self.gc_params()  # GCParams checks every field's range

    def gc_params(self):
        from cbtools.lfd.gc.gc import GCParams

        return GCParams(n_angles=self.n_angles, section_window=self.section_window,
                        orientation_window=self.orientation_window, object_size=self.object_size,
                        plane_axis=self.plane_axis, curve_samples=self.curve_samples,
                        tangent_length=self.tangent_length, hull=self.hull, insertion=self.insertion)
