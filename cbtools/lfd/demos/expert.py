"""The scripted expert: ceiling-tile demonstrations as a person gives them in the simulator.

The expert carries the (already gripped) tile from below the grid into the target cell the
way installers do: tilt the tile and yaw it so that its cut through the grid plane runs along
the opening's diagonal, push it up *in its own plane* (so that cut stays put) until it clears
the flanges, level and square it in the plenum, then lower it onto the flanges.

On the realistic cell (`CellSpec.webs`: T-bar webs, the arm and gripper checked) the steep
insertion of the simple cell is infeasible for a centre-gripping arm: the tool axis leaves the
tilted tile's centre along its normal and crosses the grid plane far outside the opening
(docs/lfd.md). There the expert uses the wrist-friendly insertion of `keyframes_low`: a low
tilt (20-24 deg), the cut line offset towards the low edge, pushed up in-plane until the low
edge is just under the flanges, lifted straight up through them, levelled just above the webs
and only then slid over the cell centre and squared. Every try is also executed: the batched
IK turns it into joints and `evaluate.arm_collision` checks every robot link and the gripper,
as a person at the simulator's controls would see the arm touch the grid and redo the motion.

Human variability (seeded): tilt/yaw/clearances differ per demonstration, segment speeds
differ, the person idles between segments, the recording rate differs (2,000-6,000 samples),
and a smooth tremor of a few mm and 1-2 degrees rides on the motion (smaller during the
final careful placement). Every demonstration is checked against the scene's boxes; a try
that touches the grid or a duct is discarded, as a person would redo it.

Poses are tile poses in the world frame, (N, 7) [x, y, z, qx, qy, qz, qw].
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from cbtools.errors import BadInput
from cbtools.sim import ceiling as C

SIDES = ((1, 45.0), (-1, -45.0))
"""Insertion options (tilt sign, yaw deg): the tile's raised edge swings towards -x+y or -x-y."""


@dataclass(frozen=True)
class ExpertStyle:
    """How much one person's demonstrations vary."""

    speed: tuple[float, float] = (0.12, 0.30)
    """Range of the mean speed of a segment, m/s."""
    turn_speed_deg: tuple[float, float] = (25.0, 50.0)
    """Range of the mean turning speed of a segment, deg/s."""
    pause_s: tuple[float, float] = (0.3, 2.5)
    """Range of an idle pause between segments, s."""
    pause_prob: float = 0.5
    """Chance of a pause after each segment."""
    samples: tuple[int, int] = (2000, 6000)
    """Range of the number of recorded samples."""
    pos_noise_m: float = 0.003
    """Std of the smooth positional tremor, m."""
    rot_noise_deg: float = 1.5
    """Std of the smooth orientation tremor, deg."""
    rot_drift_deg: float = 0.0
    """Std of a slow orientation drift (about 0.1 Hz: the wrist wanders off and is corrected)
    on top of the tremor, deg (the realistic cell: ceiling.ROT_DRIFT_DEG)."""
    placement_noise_scale: float = 0.08
    """Tremor scale during the final descent onto the flanges (careful placement)."""
    tilt_deg: tuple[float, float] = (50.0, 60.0)
    """Range of the insertion tilt, deg."""
    yaw_jitter_deg: float = 4.0
    """Half-range of the yaw about the nominal +/-45 deg, deg."""
    start_spread_m: float = 0.04
    """Std of the start position about the nominal start, m."""
    low_tilt_deg: tuple[float, float] = (21.0, 23.0)
    """Realistic cell (`keyframes_low`): range of the insertion tilt, deg. Measured on nominal
    insertions into cells (2, 0) and (2, 1), both sides: at offsets of 0.06-0.08 m, 20-24 deg
    clears the tile and the arm; 26 deg brings the gripper or link 5 into a bar; at 20 deg
    and 0.05 m the tile's raised edge meets the far webs."""
    low_offset_m: tuple[float, float] = (0.065, 0.085)
    """Realistic cell: range of the low edge's offset from the cell centre (towards the low
    side) where it passes the flanges, m; 0.04-0.05 m brings the gripper column into the bar
    on the raised side, 0.09 m at 26 deg link 5."""
    low_level_m: tuple[float, float] = (0.075, 0.10)
    """Realistic cell: range of the levelled tile's bottom above the installation plane while
    it is slid and squared, m (the suction plate, 30 mm under it, passes over the 38 mm webs)."""
    low_yaw_jitter_deg: float = 1.0
    """Realistic cell: half-range of the yaw about the nominal +/-45 deg, deg."""
    careful_noise_scale: float = 0.3
    """Realistic cell: tremor and drift scale while the tile is pushed and lifted through the
    flanges (the person slows down and steadies the tile where it passes within 2-3 cm of the
    bars; the full noise leaves no try that clears them)."""

    def __post_init__(self):
        lo, hi = self.samples
        if not (2 <= lo <= hi):
            raise ValueError(f"samples range {self.samples} must be increasing and >= 2")
        if self.pos_noise_m < 0 or self.rot_noise_deg < 0 or self.rot_drift_deg < 0:
            raise ValueError("noise levels must be >= 0")


@dataclass(frozen=True)
class Demo:
    """One demonstration: tile poses over time."""

    name: str
    t_ns: np.ndarray
    """(N,) int64 sample times, ns."""
    poses: np.ndarray
    """(N, 7) tile poses, world frame."""
    target: tuple[int, int]
    side: int
    """Index into SIDES of the insertion the expert chose."""


def nominal_start(cell: C.CellSpec) -> np.ndarray:
    """Where the expert starts below the target cell: tile level, 0.55 m under the grid, (3,)."""
    return C.cell_center(*cell.target) + np.array([-0.20, 0.0, -0.55])


def keyframes(cell: C.CellSpec, start: np.ndarray, side: int, tilt_deg: float, yaw_deg: float,
              below: float = 0.05, above: float = 0.045, level_h: float = 0.16,
              start_yaw_deg: float = 0.0) -> tuple[np.ndarray, list[str]]:
    """Keyframe tile poses (K, 7) of one installation and the segment names between them."""
    sigma, _ = SIDES[side]
    th = np.radians(tilt_deg)
    half, t = C.TILE_SIZE[0] / 2, C.TILE_SIZE[2]
    c = C.cell_center(*cell.target)
    mid = c - [0.0, 0.0, C.FLANGE_THICKNESS / 2]
    r_ins = Rotation.from_euler("z", yaw_deg, degrees=True) * Rotation.from_euler("x", sigma * tilt_deg, degrees=True)
    u = r_ins.apply([0.0, sigma * 1.0, 0.0])               # in-plane "up" (z component sin th)
    # the tile's vertical half extent when tilted: half sin th + t/2 cos th
    vert = half * np.sin(th) + t / 2 * np.cos(th)
    lam_in = -(vert + C.FLANGE_THICKNESS / 2 + below) / np.sin(th)
    lam_out = (vert + C.FLANGE_THICKNESS / 2 + above) / np.sin(th)
    rest = cell.target_center()
    level_yawed = Rotation.from_euler("z", yaw_deg, degrees=True)
    poses = [
        (start, Rotation.from_euler("z", start_yaw_deg, degrees=True)),
        (mid + (lam_in - 0.12) * u, r_ins),                  # lined up under the opening
        (mid + lam_out * u, r_ins),                          # pushed through in its own plane
        (rest + [0.0, 0.0, level_h], level_yawed),           # levelled in the plenum
        (rest + [0.0, 0.0, level_h], Rotation.identity()),   # squared with the grid
        (rest + [0.0, 0.0, 0.03], Rotation.identity()),      # hovering over the flanges
        (rest + [0.0, 0.0, 0.002], Rotation.identity()),     # set down (2 mm to release)
    ]
    names = ["approach", "insert", "level", "square", "lower", "place"]
    return np.array([np.r_[p, r.as_quat()] for p, r in poses]), names


def keyframes_low(cell: C.CellSpec, start: np.ndarray, side: int, tilt_deg: float, yaw_deg: float,
                  offset: float = 0.07, level_bottom: float = 0.085, start_yaw_deg: float = 0.0,
                  back: float = 0.10, gap: float = 0.022, clear: float = 0.012) -> tuple[np.ndarray, list[str]]:
    """Keyframe tile poses (K, 7) of the wrist-friendly insertion (realistic cell) and the
    segment names between them.

    The tile, yawed `yaw_deg` and tilted `tilt_deg` about its own x edge (which then runs along
    the opening's diagonal), is pushed up in its own plane until its low edge (bottom face) is
    `gap` m under the flanges, `offset` m from the cell centre towards the low side; lifted
    straight up until that edge is `clear` m over the flanges; levelled with its bottom
    `level_bottom` m above the plane, its low edge still where it came through; slid over the
    cell centre, squared with the grid, and set down."""
    sigma, _ = SIDES[side]
    half, t = C.TILE_SIZE[0] / 2, C.TILE_SIZE[2]
    c = C.cell_center(*cell.target)
    r_yaw = Rotation.from_euler("z", yaw_deg, degrees=True)
    r_ins = r_yaw * Rotation.from_euler("x", sigma * tilt_deg, degrees=True)
    u = r_ins.apply([0.0, sigma * 1.0, 0.0])               # in-plane "up"
    uh = np.r_[u[:2], 0.0] / np.linalg.norm(u[:2])          # its horizontal direction
    low_edge = -half * u + t / 2 * r_ins.apply([0.0, 0.0, -1.0])   # low edge, bottom face, from the centre
    p_low = c - offset * uh
    p_low[2] = C.GRID_Z - C.FLANGE_THICKNESS - gap
    pushed = p_low - low_edge
    lifted = pushed + [0.0, 0.0, C.FLANGE_THICKNESS + gap + clear + t / np.cos(np.radians(tilt_deg))]
    z_level = C.GRID_Z + level_bottom + t / 2
    levelled = np.r_[(lifted + low_edge + half * uh)[:2], z_level]
    rest = cell.target_center()
    over = np.r_[rest[:2], z_level]
    poses = [
        (start, Rotation.from_euler("z", start_yaw_deg, degrees=True)),
        (pushed - (2 * half + back) * u, r_ins),             # lined up under the opening
        (pushed, r_ins),                                     # pushed up in its own plane
        (lifted, r_ins),                                     # low edge lifted through the flanges
        (levelled, r_yaw),                                   # levelled just above the webs
        (over, r_yaw),                                       # slid over the cell centre
        (over, Rotation.identity()),                         # squared with the grid
        (rest + [0.0, 0.0, 0.03], Rotation.identity()),      # hovering over the flanges
        (rest + [0.0, 0.0, 0.002], Rotation.identity()),     # set down (2 mm to release)
    ]
    names = ["approach", "insert", "lift", "level", "centre", "square", "lower", "place"]
    return np.array([np.r_[p, r.as_quat()] for p, r in poses]), names


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _smooth_noise(rng: np.random.Generator, t: np.ndarray, dims: int, std: float, hz: float = 0.7) -> np.ndarray:
    """Band-limited noise of standard deviation `std` sampled at times t (s): (N, dims)."""
    if std == 0:
        return np.zeros((len(t), dims))
    k = max(4, int(np.ceil((t[-1] - t[0]) * hz)) + 2)
    knots = np.linspace(t[0], t[-1], k)
    vals = rng.normal(0.0, std, size=(k, dims))
    return np.stack([np.interp(t, knots, vals[:, d]) for d in range(dims)], -1) * np.sqrt(1.5)


def _timeline(key: np.ndarray, names: list[str], rng: np.random.Generator, style: ExpertStyle):
    """Segment start/end times with human speeds and pauses; returns (t0, t1) arrays, total."""
    t, t0s, t1s = 0.0, [], []
    for k, name in enumerate(names):
        dist = np.linalg.norm(key[k + 1, :3] - key[k, :3])
        ang = np.degrees((Rotation.from_quat(key[k + 1, 3:]) * Rotation.from_quat(key[k, 3:]).inv()).magnitude())
        slow = 0.35 if name in ("lower", "place", "lift") else 1.0     # careful at the flanges
        dur = max(dist / (rng.uniform(*style.speed) * slow), ang / rng.uniform(*style.turn_speed_deg), 0.4)
        t0s.append(t)
        t += dur
        t1s.append(t)
        if rng.random() < style.pause_prob:
            t += rng.uniform(*style.pause_s)
    return np.array(t0s), np.array(t1s), t + rng.uniform(0.2, 1.0)


def sample_motion(key: np.ndarray, names: list[str], rng: np.random.Generator,
                  style: ExpertStyle) -> tuple[np.ndarray, np.ndarray]:
    """Times (N,) s and noisy tile poses (N, 7) along the keyframes, human style."""
    t0s, t1s, total = _timeline(key, names, rng, style)
    n = int(rng.integers(style.samples[0], style.samples[1] + 1))
    t = np.sort(rng.uniform(0.0, total, n))
    t[0], t[-1] = 0.0, total
    seg = np.clip(np.searchsorted(t0s, t, side="right") - 1, 0, len(names) - 1)
    s = np.clip((t - t0s[seg]) / (t1s[seg] - t0s[seg]), 0.0, 1.0)
    s = np.clip(_min_jerk(s), 0.0, 1.0)
    pos = key[seg, :3] + s[:, None] * (key[seg + 1, :3] - key[seg, :3])
    rots = Rotation.from_quat(key[:, 3:])
    quat = np.empty((n, 4))
    for k in range(len(names)):
        m = seg == k
        if m.any():
            quat[m] = Slerp([0.0, 1.0], rots[k:k + 2])(s[m]).as_quat()
    # tremor, calmer during the careful placement at the end
    scale = np.where(np.isin(seg, [names.index("lower"), names.index("place")]), style.placement_noise_scale, 1.0)
    if "lift" in names:       # the wrist-friendly insertion: steady through the flanges
        scale = np.where(np.isin(seg, [names.index("insert"), names.index("lift")]), style.careful_noise_scale, scale)
    scale = np.convolve(scale, np.ones(51) / 51, mode="same")
    scale[-25:] = scale[-26]
    pos = pos + scale[:, None] * _smooth_noise(rng, t, 3, style.pos_noise_m)
    pos = pos + scale[:, None] * rng.normal(0.0, 0.0003, size=pos.shape)      # sensor jitter
    rotvec = _smooth_noise(rng, t, 3, np.radians(style.rot_noise_deg))
    rotvec = rotvec + _smooth_noise(rng, t, 3, np.radians(style.rot_drift_deg), hz=0.1)   # no draw when 0
    tremor = Rotation.from_rotvec(scale[:, None] * rotvec)
    quat = (tremor * Rotation.from_quat(quat)).as_quat()
    quat *= np.sign(quat[:, 3:4] + 1e-12)                  # one hemisphere (qw >= 0)
    return t, np.c_[pos, quat]


def collides(cell: C.CellSpec, poses: np.ndarray, margin: float = 0.003) -> bool:
    """Does the tile touch any grid bar, obstacle or the deck along `poses` (N, 7)?

    Setting the tile down on its own flanges (`ceiling.in_landing_zone`) is exempt."""
    keep = poses[~C.in_landing_zone(cell, poses)]
    return bool(C.tile_overlaps(keep[::2], cell.boxes(), margin=margin).any())


def choose_side(cell: C.CellSpec, start: np.ndarray, robot: str = "kr120", arm: bool = True) -> int:
    """The first insertion option (SIDES order) whose nominal motion clears the scene (with
    `arm` False the robot is not checked on the realistic cell: the tile alone)."""
    for side in range(len(SIDES)):
        if cell.webs:
            key, _ = keyframes_low(cell, start, side, 22.0, SIDES[side][1])
            path = _dense_path(key)
            # 2 cm of room from ducts and deck; the grid, which this insertion passes within
            # a few centimetres of by design, at the demonstration's own 3 mm; and the arm
            clear = not C.tile_overlaps(path, tuple(cell.obstacles) + (cell.deck(),), margin=0.02).any()
            if clear and not collides(cell, path) and not (arm and arm_hits(cell, path, robot)):
                return side
            continue
        key, _names = keyframes(cell, start, side, 55.0, SIDES[side][1])
        path = _dense_path(key)
        # 2 cm of room from flanges, ducts and deck; the webs, which the tile passes within
        # millimetres of by design, at the demonstration's own 3 mm
        if not collides(replace(cell, webs=False), path, margin=0.02) and not collides(cell, path):
            return side
    return 0


_ARM_TOOLS: dict = {}


def arm_hits(cell: C.CellSpec, poses: np.ndarray, robot: str = "kr120", step_m: float = 0.004) -> str:
    """'' if `robot` can carry the tile along `poses` (N, 7) without any link or the gripper
    touching the scene; else what touches ('<part>-<box>', or 'unreachable').

    The poses are thinned to one every `step_m` of tile-corner motion, solved by the batched IK
    from the first (as `ik` does) and checked by `evaluate.arm_collision`. The solver and the
    pybullet world are made once per process."""
    from cbtools.lfd.execution.evaluate import arm_collision
    from cbtools.lfd.execution.ik import IKConfig, IKSolver
    from cbtools.sim.ceiling_world import CeilingWorld

    corners = C.tile_corners(poses)
    step = np.r_[0.0, np.abs(np.diff(corners, axis=0)).max(axis=(1, 2))]
    keep = np.flatnonzero(np.diff(np.floor(np.cumsum(step) / step_m), prepend=-1) > 0)
    keep = np.union1d(keep, [len(poses) - 1])
    sub = poses[keep]
    if robot not in _ARM_TOOLS:
        _ARM_TOOLS[robot] = (IKSolver(IKConfig(robot=robot)), CeilingWorld(cell, robot))
    solver, world = _ARM_TOOLS[robot]
    res = solver.solve(C.tool_from_tile(sub[None]))[0]
    if not np.all(res.reachable):
        return "unreachable"
    world.set_cell(cell)
    return arm_collision(world, res.q, sub)


def _dense_path(key: np.ndarray, per_segment: int = 60) -> np.ndarray:
    out = []
    s = np.linspace(0.0, 1.0, per_segment)
    for k in range(len(key) - 1):
        pos = key[k, :3] + s[:, None] * (key[k + 1, :3] - key[k, :3])
        q = Slerp([0.0, 1.0], Rotation.from_quat(key[k:k + 2, 3:]))(s).as_quat()
        out.append(np.c_[pos, q])
    return np.vstack(out)


def expert_demo(cell: C.CellSpec, start: np.ndarray | None, rng: np.random.Generator,
                style: ExpertStyle = ExpertStyle(), name: str = "demo", t0_ns: int = 0,
                side: int | None = None, max_tries: int = 30, robot: str = "kr120", arm: bool = True) -> Demo:
    """One collision-free demonstration into `cell` from `start` (3,) (None: the nominal start).

    On the realistic cell (`cell.webs`) the wrist-friendly insertion, and a try counts only if
    `robot` executes it without touching the scene (`arm_hits`); with `arm` False only the
    tile is checked (the CTRL videos, which do not show the robot)."""
    start = nominal_start(cell) if start is None else np.asarray(start, float)
    side = choose_side(cell, start, robot, arm) if side is None else side
    for _ in range(max_tries):
        if cell.webs:
            tilt = rng.uniform(*style.low_tilt_deg)
            yaw = SIDES[side][1] + rng.uniform(-style.low_yaw_jitter_deg, style.low_yaw_jitter_deg)
            key, names = keyframes_low(cell, start, side, tilt, yaw, offset=rng.uniform(*style.low_offset_m),
                                       level_bottom=rng.uniform(*style.low_level_m),
                                       start_yaw_deg=rng.normal(0.0, 1.0))
        else:
            tilt = rng.uniform(*style.tilt_deg)
            yaw = SIDES[side][1] + rng.uniform(-style.yaw_jitter_deg, style.yaw_jitter_deg)
            key, names = keyframes(cell, start, side, tilt, yaw, below=rng.uniform(0.04, 0.08),
                                   above=rng.uniform(0.04, 0.07), level_h=rng.uniform(0.13, 0.2),
                                   start_yaw_deg=rng.normal(0.0, 1.0))
        t, poses = sample_motion(key, names, rng, style)
        if not collides(cell, poses) and not (cell.webs and arm and arm_hits(cell, poses, robot)):
            t_ns = t0_ns + np.round(t * 1e9).astype(np.int64)
            return Demo(name, t_ns, poses, tuple(cell.target), side)
    raise BadInput(f"cell {cell.target}: the scripted expert found no collision-free way in "
                   f"after {max_tries} tries (obstacles: {', '.join(b.name for b in cell.obstacles) or 'none'})")


def refinement_demo(cell: C.CellSpec, start: np.ndarray, n: int, spread_m: float, rng: np.random.Generator,
                    tries: int = 5) -> np.ndarray | None:
    """Algorithm 4's new demonstration (N, 7), as a person gives it: from a start drawn
    N(0, spread_m) per axis about the failed `start`, with the demonstrator's noise (and drift
    on the realistic cell), at least n + 200 samples (refine aligns it onto the GC's n phases).
    None if no draw of `tries` lets the expert in."""
    style = ExpertStyle(samples=(max(2000, n + 200), max(6000, n + 2000)),
                        rot_drift_deg=C.ROT_DRIFT_DEG["realistic" if cell.webs else "simple"])
    for _ in range(tries):
        try:
            return expert_demo(cell, start + rng.normal(0.0, spread_m, 3), rng, style).poses
        except BadInput:
            continue
    return None


def collect_demos(targets=C.DEMO_TARGETS, per_target: int = 4, seed: int = 0,
                  style: ExpertStyle = ExpertStyle(), obstacles=C.SITE_DUCTS) -> list[Demo]:
    """`per_target` demonstrations into each target cell from similar starts, recorded one
    after another on one clock. Names: ``cell<ix>_<iy>_<k>``."""
    rng = np.random.default_rng(seed)
    demos, t0 = [], 0
    for target in targets:
        cell = C.CellSpec(target=tuple(target), obstacles=tuple(obstacles))
        for k in range(per_target):
            start = nominal_start(cell) + rng.normal(0.0, style.start_spread_m, 3)
            name = f"cell{target[0]}_{target[1]}_{k}".replace("-", "m")
            d = expert_demo(cell, start, rng, style, name=name, t0_ns=t0)
            demos.append(d)
            t0 = int(d.t_ns[-1]) + 5_000_000_000
    return demos
