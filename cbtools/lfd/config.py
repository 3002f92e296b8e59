"""The LfD stages' configs: one frozen dataclass per stage, its fields the stage's parameters.

Field name = pipeline key = CLI flag (`pos_tol_mm` -> `--pos-tol-mm`); annotation = type;
default = default; the string under a field = its help (cbtools/cli_stage.py derives the
commands from these). Only numpy and light cbtools modules are imported here, so building the
CLI stays instant.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from cbtools.errors import BadInput
from cbtools.params import param
from cbtools.pipeline import executors as X
from cbtools.lfd import checks as K
from cbtools.lfd import sim_names as N
from cbtools.lfd.experiment import ExperimentConfig
from cbtools.sim import ceiling as C

DEMO_TOPICS = N.DEMO_GLOB
ALIGNED_TOPICS = "/aligned/*/ee_pose"


def _text(name: str, value) -> None:
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")


def _vec(value, n: int, name: str):
    if value is None:
        return None
    if isinstance(value, str):
        from cbtools.cli_util import parse_vector
        return parse_vector(value, n, f"--{name.replace('_', '-')}")
    v = tuple(float(x) for x in value)
    if len(v) != n or not np.isfinite(v).all():
        raise BadInput(f"--{name.replace('_', '-')}: expected {n} finite numbers, got {list(value)}")
    return v


def parse_cells(text: str, flag: str = "--targets") -> tuple[tuple[int, int], ...]:
    """'2,-1;2,0' -> ((2, -1), (2, 0))."""
    cells = []
    for part in [p for p in re.split(r"[;\s]+", text.strip()) if p]:
        try:
            ix, iy = (int(v) for v in part.split(","))
        except ValueError:
            raise BadInput(f"{flag} '{text}': expected cells as IX,IY separated by ';'") from None
        cells.append((ix, iy))
    if not cells:
        raise BadInput(f"{flag} '{text}': no cell given")
    for c in cells:
        try:
            C.CellSpec(target=c)
        except ValueError as exc:
            raise BadInput(f"{flag} '{text}': {exc}") from None
    return tuple(cells)


def _robot(name) -> None:
    from cbtools.sim.robots import urdf_path

    if not isinstance(name, str):
        raise ValueError(f"robot must be a string, got {name!r}")
    urdf_path(name)   # BadInput naming the known robots


def _start(text: str, flag: str = "--start"):
    """X,Y,Z (m, world) parsed, finite, and within reach of the largest robot at the origin."""
    from cbtools.cli_util import parse_vector

    v = np.array(parse_vector(text, 3, flag))
    if not np.isfinite(v).all():
        raise BadInput(f"{flag} '{text}': expected 3 finite numbers")
    robot, reach = C.max_tile_reach()
    if np.linalg.norm(v) > reach:
        raise BadInput(f"{flag} '{text}' is {np.linalg.norm(v):.4g} m from the robot base at the world "
                       f"origin; the farthest any robot ({robot}) carries the tile is {reach:.3g} m")
    return v


def _min_success(v) -> None:
    K.number("min_success", v, hi=100, unit="%", why="< 0: no check")


# -- align, gc, reproduce, refine ------------------------------------------------------------
@dataclass(frozen=True)
class AlignConfig:
    topic: str = DEMO_TOPICS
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
        _text("topic", self.topic)
        K.number("epsilon", self.epsilon, 0, 10, unit="m")
        K.number("n", self.n, 2, K.MAX_POINTS, integer=True, why="MAX_POINTS")
        K.number("rot_scale", self.rot_scale, 0, 100, unit="m")
        K.number("window", self.window, 0, 1)
        K.number("smooth", self.smooth, 0, self.n, integer=True, why="at most n")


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
        _text("topic", self.topic)
        object.__setattr__(self, "object_size", _vec(self.object_size, 3, "object_size"))
        object.__setattr__(self, "plane_axis", _vec(self.plane_axis, 3, "plane_axis"))
        self.gc_params()  # GCParams checks every field's range

    def gc_params(self):
        from cbtools.lfd.gc import GCParams

        return GCParams(n_angles=self.n_angles, section_window=self.section_window,
                        orientation_window=self.orientation_window, object_size=self.object_size,
                        plane_axis=self.plane_axis, curve_samples=self.curve_samples,
                        tangent_length=self.tangent_length, hull=self.hull, insertion=self.insertion)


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
        object.__setattr__(self, "start", _vec(self.start, 3, "start"))
        object.__setattr__(self, "target", _vec(self.target, 3, "target"))
        K.choice("method", self.method, ("gc", "gco1", "gco"))
        K.number("eta_outside", self.eta_outside, 0, 1)
        K.number("coplanar_tol", self.coplanar_tol, 0, 10, unit="m")


@dataclass(frozen=True)
class RefineConfig:
    cell: tuple[int, int] | None = None
    """Target cell ix, iy of the experiment's ceiling (cbtools.sim.ceiling.site)."""
    cell_file: str = ""
    """JSON scene instead: a CellSpec dict (target, obstacles, ...) or a list of {lo, hi} boxes."""
    demo_topic: str = DEMO_TOPICS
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
            c = _vec(self.cell, 2, "cell")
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
        _text("demo_topic", self.demo_topic)
        K.choice("method", self.method, ("gc", "gco1", "gco"))
        K.number("epsilon", self.epsilon, 0, 10, unit="m")
        K.number("margin", self.margin, 0, 1, unit="m")


# -- collect-demos, ik, evaluate, lfd-experiment --------------------------------------------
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
        cells = parse_cells(self.targets)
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
            _start(self.start)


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
        _robot(self.robot)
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
        if self.target:
            if len(parse_cells(self.target, "--target")) != 1:
                raise ValueError(f"target must be one cell IX,IY, got {self.target!r}")
        if not isinstance(self.topic, str) or not self.topic:
            raise ValueError(f"topic must be a non-empty string, got {self.topic!r}")
        _robot(self.robot)
        K.number("threshold_cm3", self.threshold_cm3, 0, TILE_VOLUME_CM3, lo_open=True, unit="cm^3",
                 why="the tile's volume")
        _min_success(self.min_success)
        K.number("processes", self.processes, 1, K.MAX_PROCESSES, integer=True, why="MAX_PROCESSES")


@dataclass(frozen=True)
class ExperimentStageConfig(ExperimentConfig):
    min_success: float = -1.0
    """Fail (exit 1) when the GCO or the phase-2 success rate (GCOT + refinement with --refine,
    else GCOT) is below this percentage; < 0: no check."""
    save_paths: int = 2
    """Tile paths of the first trials of each method written to the log (for the view)."""
    executor: str = param("local", choices=X.EXECUTORS, help=X.EXECUTOR_HELP)
    ray_address: str = param("", help=X.ADDRESS_HELP)

    def redacted(self, params: dict) -> dict:
        return X.without_placement(params)   # where it ran changes no result

    def __post_init__(self):
        super().__post_init__()
        X.check_placement(self.executor, self.ray_address)
        _min_success(self.min_success)
        K.number("save_paths", self.save_paths, 0, K.MAX_STARTS, integer=True, why="MAX_STARTS")
