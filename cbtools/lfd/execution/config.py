"""The configs of ik and evaluate: one frozen dataclass per stage, its fields the stage's parameters.

Field name = pipeline key = CLI flag; annotation = type; default = default; the string under a
field = its help (cbtools/cli_stage.py derives the commands from these).
Only numpy and light cbtools modules are imported here, so building the CLI stays instant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.lfd import checks as K
from cbtools.lfd import names as N
from cbtools.params import param
from cbtools.pipeline import executors as X
from cbtools.sim import ceiling as C


@dataclass(frozen=True)
class IKStageConfig:
    robot: str = "kr120"
    """Robot description (kr120, kr120_e1, kr5)."""
    topic: str = N.TRAJECTORY_TOPIC
    """Glob of the PoseStamped trajectories; each gives <prefix>/joint_states."""
    frame: str = "tile"
    """What the poses are: 'tile' (the carried tile's centre) or 'tool0' (the flange)."""
    pos_tol_mm: float = 0.5
    """Largest position error of a reachable waypoint, mm."""
    rot_tol_deg: float = 0.1
    """Largest orientation error of a reachable waypoint, deg."""
    velocity_scale: float = 0.8
    """Fraction of each joint's maximum velocity the retimed trajectory may use."""
    position_only: bool = False
    """The seed's GC (§3.5.2): the first waypoint by its full pose, every later one by position
    alone (the tile's centre with --frame tile), the orientation left to the solver."""

    def __post_init__(self):
        K.robot(self.robot)
        if not isinstance(self.topic, str) or not self.topic:
            raise ValueError(f"topic must be a non-empty string, got {self.topic!r}")
        K.choice("frame", self.frame, ("tile", "tool0"))
        K.number("pos_tol_mm", self.pos_tol_mm, 0, 1000, lo_open=True, unit="mm")
        K.number("rot_tol_deg", self.rot_tol_deg, 0, 180, lo_open=True, unit="deg")
        K.number("velocity_scale", self.velocity_scale, 0, 1, lo_open=True)


TILE_VOLUME_CM3 = float(np.prod(C.TILE_SIZE)) * 1e6
"""Largest meaningful success threshold: the whole tile outside its cell."""


@dataclass(frozen=True)
class EvaluateStageConfig:
    method: str = ""
    """Label of the trials (gc, gco1, gco, gct, gcot); empty: the reproduce stage's --method."""
    target: str = ""
    """Target cell IX,IY; empty: the cell the trajectory ends over."""
    topic: str = N.JOINTS_GLOB
    """Glob of the JointState trajectories; each is one trial."""
    robot: str = "kr120"
    """Robot description the joints belong to."""
    ducts: bool = True
    """The scene has the site's ducts."""
    threshold_cm3: float = 30.0
    """Largest non-overlap volume of a success, cm^3."""
    min_success: float = -1.0
    """Fail (exit 1) when the success rate is below this percentage; < 0: no check."""
    processes: int = 1
    """Worker processes (--executor local)."""
    cell: str = param("realistic", choices=C.CELLS,
                      help="Cell model: realistic (T-bar webs; robot links and gripper checked: "
                           "arm_collision) or simple (flanges only, the tile alone checked).")
    executor: str = param("local", choices=X.EXECUTORS, help=X.EXECUTOR_HELP)
    ray_address: str = param("", help=X.ADDRESS_HELP)

    def redacted(self, params: dict) -> dict:
        return X.without_placement(params)   # where it ran changes no result

    def __post_init__(self):
        X.check_placement(self.executor, self.ray_address)
        if self.target and len(K.parse_cells(self.target, "--target")) != 1:
            raise ValueError(f"target must be one cell IX,IY, got {self.target!r}")
        if not isinstance(self.topic, str) or not self.topic:
            raise ValueError(f"topic must be a non-empty string, got {self.topic!r}")
        K.robot(self.robot)
        K.number("threshold_cm3", self.threshold_cm3, 0, TILE_VOLUME_CM3, lo_open=True, unit="cm^3",
                 why="the tile's volume")
        K.min_success(self.min_success)
        K.number("processes", self.processes, 1, K.MAX_PROCESSES, integer=True, why="MAX_PROCESSES")
