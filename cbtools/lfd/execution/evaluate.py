"""Execute joint trajectories in the pybullet cell and score each installation trial.

A trial is a joint trajectory (N, dof) for one scene. It fails `unreachable` when its IK
reported any waypoint out of reach (it is then not executed), `collision` when the gripped
tile touches a flange, a web, a duct or the deck on the way (setting it down on the target's
own flanges excepted, `ceiling.in_landing_zone`), `arm_collision` (with `EvalConfig.arm`, the
realistic cell) when a robot link or the gripper (`ceiling.GRIPPER_BOXES`) does, and `threshold`
when the released tile comes to rest with more than `threshold_cm3` of its volume outside the
target tile volume (§3.6.3).

`evaluate_trials` runs trials in one process or fans them out over a process pool; each trial
is independent (its own scene and trajectory), so the same list can be sharded onto Ray.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cbtools.sim import ceiling as C
from cbtools.sim.ceiling_world import settle

FAILURES = ("collision", "arm_collision", "threshold", "unreachable")
MAX_SETTLE_S = 10.0
"""Longest simulated settle after the release, s (240 physics steps a second)."""
MIN_STEP = 1e-4
"""Finest checking spacing of the tile's corners, m (max_step below it only multiplies work)."""


class TrialTooLong(ValueError):
    """A trial would need more than MAX_REPLAY_POSES checked tile poses."""


@dataclass(frozen=True)
class EvalConfig:
    """How a trial is executed and judged."""

    robot: str = "kr120"
    """Robot description the joint trajectories are for."""
    threshold_cm3: float = 30.0
    """Largest non-overlap volume of a successful installation, cm^3 (the paper's 30)."""
    settle_s: float = 0.75
    """Simulated time after releasing the tile before it is measured, s."""
    contact_tol: float = 0.0
    """Distance below which the tile counts as touching, m (0: actual contact)."""
    max_step: float = 0.003
    """Largest motion of any tile corner between two checked poses, m: longer steps between
    waypoints are executed as joint-space interpolations checked at this spacing (a 6 mm
    flange cannot be jumped over)."""
    processes: int = 1
    """Worker processes for a list of trials."""
    arm: bool = False
    """Also check every robot link (pybullet, the URDF's collision shapes) and the gripper
    (ceiling.GRIPPER_BOXES) against the scene at every checked pose: `arm_collision`."""

    def __post_init__(self):
        from cbtools.lfd.checks import MAX_PROCESSES, number
        from cbtools.sim.robots import urdf_path

        urdf_path(self.robot)
        number("threshold_cm3", self.threshold_cm3, 0, lo_open=True, unit="cm^3")
        number("settle_s", self.settle_s, 0, MAX_SETTLE_S, unit="s")
        number("contact_tol", self.contact_tol, 0, 0.05, unit="m", why="distances are queried within 5 cm")
        number("max_step", self.max_step, MIN_STEP, 1.0, unit="m")
        number("processes", self.processes, 1, MAX_PROCESSES, integer=True, why="MAX_PROCESSES")


@dataclass
class Trial:
    """One trial to execute."""

    method: str
    index: int
    cell: C.CellSpec
    q: np.ndarray
    """(N, dof) joint positions, rad."""
    reachable: np.ndarray | None = None
    """(N,) bool from the IK; None: all reachable."""
    start: np.ndarray | None = None
    """(3,) tile start position, world m (None: taken from the first waypoint)."""
    refined: bool = False
    source: str = ""
    """Where the trial came from ('file: topic'), for messages."""


@dataclass
class TrialResult:
    method: str
    trial: int
    success: bool
    failure_reason: str
    collided_with: str
    non_overlap_cm3: float
    threshold_cm3: float
    min_clearance_m: float
    start: np.ndarray
    target: np.ndarray
    target_cell: tuple[int, int]
    n_waypoints: int
    n_unreachable: int
    refined: bool = False
    rest_pose: np.ndarray = field(default_factory=lambda: np.full(7, np.nan))

    def to_msg(self, stamp: dict) -> dict:
        """As a cbtools_msgs/msg/TrialResult message dict."""
        return {"header": {"stamp": stamp, "frame_id": "world"}, "method": self.method,
                "trial": int(self.trial), "success": bool(self.success),
                "failure_reason": self.failure_reason, "collided_with": self.collided_with,
                "non_overlap_cm3": float(self.non_overlap_cm3), "threshold_cm3": float(self.threshold_cm3),
                "min_clearance_m": float(self.min_clearance_m),
                "start": dict(zip("xyz", map(float, self.start))),
                "target": dict(zip("xyz", map(float, self.target))),
                "target_cell": [int(v) for v in self.target_cell], "n_waypoints": int(self.n_waypoints),
                "n_unreachable": int(self.n_unreachable), "refined": bool(self.refined)}


def run_trial(world, trial: Trial, cfg: EvalConfig) -> TrialResult:
    """Execute one trial in `world` (a CeilingWorld) and judge it."""
    cell = trial.cell
    world.set_cell(cell)
    q = np.asarray(trial.q, float)
    if q.size == 0:
        q = q.reshape(0, len(world.joints))
    ok = np.ones(len(q), bool) if trial.reachable is None else np.asarray(trial.reachable, bool).copy()
    if q.ndim != 2 or q.shape[1:] != (len(world.joints),) or ok.shape != (len(q),):
        raise ValueError(f"trial {trial.method} {trial.index}: joints of shape {q.shape} (reachable "
                         f"{ok.shape}); expected (N, {len(world.joints)}) for robot {cfg.robot}")
    ok &= np.isfinite(q).all(axis=1)   # a NaN / inf waypoint cannot be executed: unreachable
    n_bad = int((~ok).sum())
    target = cell.target_center()
    base = dict(method=trial.method, trial=trial.index, threshold_cm3=cfg.threshold_cm3, target=target,
                target_cell=tuple(cell.target), n_waypoints=len(q), n_unreachable=n_bad, refined=trial.refined)
    if n_bad or len(q) == 0:
        start = trial.start if trial.start is not None else np.full(3, np.nan)
        return TrialResult(success=False, failure_reason="unreachable", collided_with="",
                           non_overlap_cm3=float("nan"), min_clearance_m=float("nan"), start=start, **base)
    # kinematic replay: tile poses from pybullet's own FK of every waypoint, and of joint-space
    # interpolations wherever a tile corner would move more than max_step between waypoints
    poses = _replay(world, q)
    step = np.abs(np.diff(C.tile_corners(poses), axis=0)).max(axis=(1, 2)) * np.sqrt(3)
    # the spacing matters only where the tile comes within 5 cm of a box (or jumps further)
    near5 = C.tile_overlaps(poses, world.boxes, margin=0.05).any(axis=1)
    long = (step > cfg.max_step) & (near5[:-1] | near5[1:] | (step > 0.05))
    if np.any(long):
        k = np.where(long, np.ceil(step / cfg.max_step), 1).astype(int)
        from cbtools.lfd.checks import MAX_REPLAY_POSES

        if k.sum() + 1 > MAX_REPLAY_POSES:
            raise TrialTooLong(f"{trial.source or f'trial {trial.method} {trial.index}'}: executing it needs "
                               f"{int(k.sum()) + 1} checked tile poses ({len(q)} waypoints, steps up to "
                               f"{step.max():.3g} m, max_step {cfg.max_step:g} m); at most "
                               f"MAX_REPLAY_POSES = {MAX_REPLAY_POSES}")
        q = np.vstack([q[:1]] + [q[i] + (np.arange(1, k[i] + 1) / k[i])[:, None] * (q[i + 1] - q[i])
                                 for i in range(len(k))])
        poses = _replay(world, q)
        near5 = C.tile_overlaps(poses, world.boxes, margin=0.05).any(axis=1)
    start = poses[0, :3] if trial.start is None else np.asarray(trial.start, float)
    # exact boxes test first; pybullet's distance only where the tile comes within 5 cm
    near = near5 & ~C.in_landing_zone(cell, poses)
    clearance, hit = 0.05, ""
    for i in np.flatnonzero(near):
        world.place_tile(poses[i])
        d, name = world.closest(0.05)
        clearance = min(clearance, d)
        if d < cfg.contact_tol and not hit:
            hit = name
    arm_hit = arm_collision(world, q, poses) if cfg.arm and not hit else ""
    rest = settle(poses[-1], world.boxes, cfg.settle_s)
    volume = C.non_overlap_volume(rest, cell.target_pose())
    if hit:
        reason = "collision"
    elif arm_hit:
        reason, hit = "arm_collision", arm_hit
    elif volume > cfg.threshold_cm3:
        reason = "threshold"
    else:
        reason = ""
    return TrialResult(success=not reason, failure_reason=reason, collided_with=hit, non_overlap_cm3=volume,
                       min_clearance_m=clearance, start=start, rest_pose=rest, **base)


def arm_collision(world, q: np.ndarray, tile_poses: np.ndarray) -> str:
    """'<part>-<box>' of the first pose (joints q (N, dof), tile poses (N, 7)) where a robot
    link (pybullet closest points, penetration or contact) or a gripper box (exact separating
    axes) touches the scene; '' if none."""
    from cbtools.lfd.reproduce.refine import boxes_array, obb_aabb_overlap
    from cbtools.sim.ceiling import GRIPPER_BOXES, _rotations, tool_from_tile

    boxes = boxes_array(world.boxes)
    tool = tool_from_tile(tile_poses)
    rot = _rotations(tool[:, 3:])
    first = len(q)
    part = ""
    for _k, (centre, size) in enumerate(GRIPPER_BOXES):
        pose = np.c_[tool[:, :3] + rot @ np.asarray(centre), tool[:, 3:]]
        ov = obb_aabb_overlap(pose, size, boxes).any(axis=1)
        if ov.any() and int(np.argmax(ov)) < first:
            first = int(np.argmax(ov))
            j = int(np.flatnonzero(obb_aabb_overlap(pose[first:first + 1], size, boxes)[0])[0])
            part = f"gripper-{world.boxes[j].name}"
    pb = world.pb
    for i in range(first):
        world.set_joints(q[i])
        pts = pb.getClosestPoints(world.robot, world.scene, 0.0, physicsClientId=world.cid)
        if pts:
            link = pb.getJointInfo(world.robot, pts[0][3], physicsClientId=world.cid)[12].decode() \
                if pts[0][3] >= 0 else "base_link"
            return f"{link}-{world.boxes[pts[0][4]].name}"
    return part


def _replay(world, q: np.ndarray) -> np.ndarray:
    """Tile poses (N, 7) for joint positions (N, dof), by pybullet's forward kinematics."""
    tool = np.empty((len(q), 7))
    for i, qi in enumerate(q):
        world.set_joints(qi)
        tool[i] = world.tool_pose()
    return C.tile_from_tool(tool)


def _worker(args):
    trials, cfg = args
    from cbtools.sim.ceiling_world import CeilingWorld

    if not trials:
        return []
    with CeilingWorld(trials[0].cell, cfg.robot) as world:
        return [run_trial(world, t, cfg) for t in trials]


def evaluate_trials(trials: list[Trial], cfg: EvalConfig = EvalConfig(), progress=None) -> list[TrialResult]:
    """Execute every trial; results in the order of `trials`. `progress(n_done)` is called
    as trials finish (one process: after each; otherwise after each shard). The trials run as
    shards on the stage's executor (cbtools.pipeline.executors: `cfg.processes` local processes
    unless it runs on Ray), one simulated world per shard."""
    from cbtools.pipeline import executors

    ex = executors.current(cfg.processes)
    if (ex.name == "local" and ex.parallelism == 1) or len(trials) < 2:
        from cbtools.sim.ceiling_world import CeilingWorld

        out = []
        if not trials:
            return out
        with CeilingWorld(trials[0].cell, cfg.robot) as world:
            for t in trials:
                out.append(run_trial(world, t, cfg))
                if progress:
                    progress(1)
        return out
    n_shards = min(len(trials), ex.parallelism)       # one world per worker
    shards = [trials[k::n_shards] for k in range(n_shards)]
    results: list = [None] * len(trials)
    for k, res in enumerate(ex.map(_worker, shards, shared=(cfg,), passthrough=(TrialTooLong,),
                                   sizes=[len(s) for s in shards], unit="trial")):
        for j, r in enumerate(res):
            results[k + j * n_shards] = r
        if progress:
            progress(len(res))
    return results


def summarize(results: list[TrialResult]) -> dict:
    """Counts per outcome of a list of results (one method)."""
    n = len(results)
    ok = sum(r.success for r in results)
    vols = [r.non_overlap_cm3 for r in results if np.isfinite(r.non_overlap_cm3)]
    out = {"trials": n, "successes": ok, "success_rate": ok / n if n else float("nan"),
           "refined": sum(r.refined for r in results),
           "mean_non_overlap_cm3": float(np.mean(vols)) if vols else float("nan")}
    for f in FAILURES:
        key = {"collision": "collisions", "arm_collision": "arm_collisions"}.get(f, f)
        out[key] = sum(r.failure_reason == f for r in results)
    return out
