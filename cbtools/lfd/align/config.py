"""align's config: a frozen dataclass, its fields the stage's parameters.

Field name = pipeline key = CLI flag; annotation = type; default = default; the string under a
field = its help (cbtools/cli_stage.py derives the command from it).
Only numpy and light cbtools modules are imported here, so building the CLI stays instant.
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.lfd import checks as K
from cbtools.lfd import names as N


@dataclass(frozen=True)
class AlignConfig:
    topic: str = N.DEMO_GLOB
    """Glob of the demonstration topics (geometry_msgs/PoseStamped)."""
    epsilon: float = 0.002
    """RDP tolerance (m) in the [x, y, z, rot_scale * q] feature space."""
    n: int = 1500
    """Points per aligned demonstration."""
    rot_scale: float = 0.5
    """Metres one unit of quaternion distance counts as in RDP and DTW (0: position only)."""
    window: float = 0.25
    """DTW Sakoe-Chiba window as a fraction of n (0: none)."""
    smooth: int = 5
    """Moving-average width (samples) applied to the DTW index map."""

    def __post_init__(self):
        K.text("topic", self.topic)
        K.number("epsilon", self.epsilon, 0, 10, unit="m")
        K.number("n", self.n, 2, K.MAX_POINTS, integer=True, why="MAX_POINTS")
        K.number("rot_scale", self.rot_scale, 0, 100, unit="m")
        K.number("window", self.window, 0, 1)
        K.number("smooth", self.smooth, 0, self.n, integer=True, why="at most n")
