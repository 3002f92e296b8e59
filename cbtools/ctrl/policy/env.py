"""The CTRL learner's environment (§3.4.4, issue 13): the KR120 carrying a tile in the ceiling cell.

State: the tile's centre (3,) world m, its tilt and yaw (rad); the tile's orientation is
Rz(yaw) * Rx(tilt) (xyzw quaternion), i.e. tilted about its own x edge, then yawed. An
episode starts at the scene's start, level, yaw 0, and lasts T - 1 steps (T = video frames):
after step k the tile is at frame k + 1 of the video the reward compares it with.

Action in [-1, 1]^5: deltas (x, y, z, tilt, yaw) scaled by `EnvConfig.max_step_m`,
`max_tilt_deg`, `max_yaw_deg` per step. The issue names x, y, z and the tile's tilt; the yaw
is needed as well: a 595 mm tile only passes the 576 mm clear opening of a cell turned along
the opening's diagonal and tilted (the scripted expert yaws +/-45 deg, `lfd.demos.expert.SIDES`).
With `EnvConfig.action_frame` 'tile' the position deltas are along the tile's own axes (one
action dimension then pushes it in its own plane, as the expert inserts it).

Each step the KR120's joints follow by pybullet's `calculateInverseKinematics` (tool0 pose =
`ceiling.tool_from_tile`), started from the previous joints; the observation is
[tile state normalised, joints normalised to [-1, 1], k / (T - 1)] (+ the scene's context
vector, given per scene, in the conditioned mode).

Contact: the motion of a step is checked at sub-steps of at most `sub_step_m` / `sub_step_deg`;
where the tile overlaps a scene box (`ceiling.tile_overlaps`, margin 0; setting it down on the
target's own flanges, `ceiling.in_landing_zone`, is exempt) it stops at that first contact pose
and the episode terminates. The frames it does not reach are scored with the frozen pose and
added to the last step's reward, so ending an episode early never raises its return.
Positions outside the workspace box about the target cell are clipped.

Reward: a callable `reward(scene_index, j, tile_pose (7,)) -> float` for frame j;
`oracle_reward` (minus the corner-by-corner distance to a reference pose: the scripted
expert's frame j of the scene, `expert_frames`, or the rest pose) or
`cbtools.ctrl.policy.reward.TranslatedReward` (Eq 3.10).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np

from cbtools.sim import ceiling as C

N_ACT = 5
"""Action size: deltas of x, y, z, tilt, yaw."""
N_STATE = 5
"""Tile state size in the observation: x, y, z, tilt, yaw."""
POS_SCALE = 0.6
"""Position normalisation, m (one grid module)."""
OBS_LIMIT = 10.0
"""Observations are clipped to +/- this (normalised values lie well inside)."""


@dataclass(frozen=True)
class EnvConfig:
    """Sizes and limits of the environment."""

    frames: int = 25
    """Video frames T; an episode is T - 1 steps."""
    max_step_m: float = 0.12
    """Largest motion of the tile's centre per step along each axis, m."""
    max_tilt_deg: float = 8.0
    """Largest tilt change per step, deg."""
    max_yaw_deg: float = 10.0
    """Largest yaw change per step, deg."""
    max_tilt_abs_deg: float = 60.0
    """The tilt is clipped to +/- this, deg."""
    max_yaw_abs_deg: float = 90.0
    """The yaw is clipped to +/- this, deg."""
    sub_step_m: float = 0.01
    """Largest motion between contact-checked sub-steps, m."""
    sub_step_deg: float = 1.0
    """Largest rotation between contact-checked sub-steps, deg."""
    half_width_m: float = 0.6
    """Workspace: this far beyond the start and the target cell's centre along x and y, m."""
    below_m: float = 0.8
    """Workspace: down to this under the installation plane, m."""
    above_m: float = 0.35
    """Workspace: up to this over the installation plane, m."""
    action_frame: str = "world"
    """'world': the position deltas are along world x, y, z; 'tile': along the tile's own axes
    (its edges and normal, before the step's rotation), so one action moves it in its plane."""
    robot: str = "kr120"
    """Robot description whose joints follow the tile (cbtools.sim.robots)."""
    ik: bool = True
    """Solve the joints every step (False: zeros in the observation; tests and benchmarks)."""

    def __post_init__(self):
        if self.frames < 2:
            raise ValueError(f"frames must be >= 2, got {self.frames}")
        for name in ("max_step_m", "max_tilt_deg", "max_yaw_deg", "sub_step_m", "sub_step_deg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


def frame_weight(j: int, frames: int) -> float:
    """Weight of frame j's reward: (j / (T - 1))^2 on every second frame (j even, j > 0), else 0
    (the reference code gives its cost every second step, weighted j^2)."""
    if j <= 0 or j % 2:
        return 0.0
    return (j / (frames - 1)) ** 2


def tile_quat(tilt: np.ndarray | float, yaw: np.ndarray | float) -> np.ndarray:
    """xyzw quaternion(s) of Rz(yaw) * Rx(tilt), (..., 4)."""
    tilt, yaw = np.asarray(tilt, float), np.asarray(yaw, float)
    sx, cx = np.sin(tilt / 2), np.cos(tilt / 2)
    sz, cz = np.sin(yaw / 2), np.cos(yaw / 2)
    return np.stack([cz * sx, sz * sx, cx * sz, cz * cx], -1)


def state_pose(state: np.ndarray) -> np.ndarray:
    """Tile pose(s) (..., 7) from state(s) (..., 5) [x, y, z, tilt, yaw]."""
    state = np.asarray(state, float)
    return np.concatenate([state[..., :3], tile_quat(state[..., 3], state[..., 4])], -1)


def rest_center(scene) -> np.ndarray:
    """Centre of the tile resting in the scene's target cell, (3,) world m."""
    return C.cell_center(*scene.target) + np.array([0.0, 0.0, C.TILE_SIZE[2] / 2])


def cell_of(scene) -> C.CellSpec:
    """The pybullet cell of a scene (the experiment's site with its ducts)."""
    return C.site(tuple(scene.target), scene.cell)


def pose_distance(pose: np.ndarray, rest: np.ndarray) -> float:
    """Mean distance of the tile's 8 corners at `pose` (7,) from those at `rest` (7,), m: zero
    only at the rest pose itself (the centre alone would let a tile yawed 45 deg look installed)."""
    return float(np.linalg.norm(C.tile_corners(pose) - C.tile_corners(rest), axis=-1).mean())


def expert_frames(scene, frames: int, seed: int = 0) -> np.ndarray:
    """The scripted expert's demonstration of the scene (`lfd.demos.expert.expert_demo` from the
    scene's start, no tremor, no pauses) as the T video frames: tile poses (T, 7) at
    linspace(t0, t_end, T) (position lerp, quaternion slerp); frame T - 1 is the tile set down."""
    from scipy.spatial.transform import Rotation, Slerp

    from cbtools.lfd.demos.expert import ExpertStyle, expert_demo

    style = ExpertStyle(pos_noise_m=0.0, rot_noise_deg=0.0, pause_prob=0.0, samples=(2000, 2000))
    demo = expert_demo(cell_of(scene), np.asarray(scene.start, float), np.random.default_rng(seed), style)
    t = demo.t_ns.astype(float)
    tq = np.linspace(t[0], t[-1], frames)
    pos = np.stack([np.interp(tq, t, demo.poses[:, i]) for i in range(3)], -1)
    quat = Slerp(t, Rotation.from_quat(demo.poses[:, 3:]))(tq).as_quat()
    return np.c_[pos, quat]


def oracle_reward(scenes: Sequence, frames: int, references: Sequence[np.ndarray] | None = None,
                  dense: bool = False) -> Callable[[int, int, np.ndarray], float]:
    """Debugging reward: minus the tile's distance (`pose_distance`, m) to the reference pose of
    frame j, weighted and scheduled like the image reward (`frame_weight`).

    references : per scene (T, 7) poses, e.g. `expert_frames`: the noise-free analogue of the
    translated reward (which compares frame j with the demonstrations translated into the
    scene); None: the rest pose in the target cell for every frame. The rest-pose version has a
    shortcut: pushed straight up, the tile stops under the flanges 1 cm from its rest pose,
    and the frozen frames score almost the maximum (see docs/ctrl.md)."""
    if references is None:
        references = [np.tile(np.r_[rest_center(s), 0.0, 0.0, 0.0, 1.0], (frames, 1)) for s in scenes]
    refs = [np.asarray(r, float) for r in references]

    def reward(scene_index: int, j: int, pose: np.ndarray) -> float:
        w = 1.0 / (frames - 1) if dense else frame_weight(j, frames)
        if w == 0.0:
            return 0.0
        return -w * pose_distance(np.asarray(pose, float), refs[scene_index][j])

    return reward


def target_contexts(scenes: Sequence) -> np.ndarray:
    """Oracle context: the target cell's centre, normalised, (S, 2) (the translated mode uses
    the CTRL context encoding of the scene's first frame instead)."""
    return np.array([C.cell_center(*s.target)[:2] / POS_SCALE / 3 for s in scenes], np.float32)


class _Kinematics:
    """pybullet DIRECT client with only the robot: IK of tool0 poses from the last joints."""

    def __init__(self, robot: str):
        from cbtools.sim import robots
        from cbtools.sim.bullet import import_pybullet, robot_joints

        self.pb = pb = import_pybullet()
        self.cid = pb.connect(pb.DIRECT)
        self.body = pb.loadURDF(str(robots.urdf_path(robot)), useFixedBase=True, physicsClientId=self.cid)
        self.names = robots.joint_names(robot)
        self.joints, self.tool = robot_joints(pb, self.body, self.cid, robot)
        movable = [i for i in range(pb.getNumJoints(self.body, physicsClientId=self.cid))
                   if pb.getJointInfo(self.body, i, physicsClientId=self.cid)[2] != pb.JOINT_FIXED]
        self.columns = [movable.index(j) for j in self.joints]
        self.lo, self.hi, _ = robots.joint_limits(robot)
        self.home = robots.home_position(robot)
        lo_all = np.full(len(movable), -10.0)
        hi_all = np.full(len(movable), 10.0)
        for c, lo, hi in zip(self.columns, self.lo, self.hi):
            lo_all[c], hi_all[c] = lo, hi
        self.limits = (lo_all.tolist(), hi_all.tolist(), (hi_all - lo_all).tolist())

    def set(self, q: np.ndarray) -> None:
        for j, v in zip(self.joints, q):
            self.pb.resetJointState(self.body, j, float(v), physicsClientId=self.cid)

    def solve(self, tool_pose: np.ndarray, q: np.ndarray, iters: int = 20) -> np.ndarray:
        """Joints (dof,) rad holding tool0 at `tool_pose` (7,), from joints `q`."""
        self.set(q)
        lo, hi, rng = self.limits
        sol = self.pb.calculateInverseKinematics(
            self.body, self.tool, tool_pose[:3].tolist(), tool_pose[3:].tolist(), lowerLimits=lo,
            upperLimits=hi, jointRanges=rng, restPoses=list(np.zeros(len(lo))), maxNumIterations=iters,
            residualThreshold=1e-4, physicsClientId=self.cid)
        return np.clip(np.asarray(sol)[self.columns], self.lo, self.hi)

    def close(self) -> None:
        if self.cid is not None:
            self.pb.disconnect(self.cid)
            self.cid = None


class TileEnv(gym.Env):
    """Gymnasium environment over the scenes (see the module docstring).

    scenes   : cbtools.ctrl.videos.scene.Scene-like (name, phase, start (3,), target (ix, iy), cell)
    reward   : reward(scene_index, j, tile_pose (7,)) -> float; None: `oracle_reward`
    contexts : (S, z) per-scene context vectors appended to the observation, or None
    After each episode `last_poses` holds the (T, 7) tile poses of its frames (the frozen
    pose repeated after a contact) and `last_contact` whether it ended in one.
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, scenes: Sequence, reward: Callable | None = None, contexts: np.ndarray | None = None,
                 cfg: EnvConfig = EnvConfig()):
        if not scenes:
            raise ValueError("TileEnv needs at least one scene")
        self.scenes = list(scenes)
        self.cfg = cfg
        self.reward_fn = reward or oracle_reward(self.scenes, cfg.frames)
        self.contexts = None if contexts is None else np.asarray(contexts, np.float32)
        if self.contexts is not None and self.contexts.shape[0] != len(self.scenes):
            raise ValueError(f"{self.contexts.shape[0]} context vectors for {len(self.scenes)} scenes")
        self.cells = [cell_of(s) for s in self.scenes]
        self.boxes = [c.boxes() for c in self.cells]
        self._box_lo = [np.array([b.lo for b in bs]) for bs in self.boxes]
        self._box_hi = [np.array([b.hi for b in bs]) for bs in self.boxes]
        self.kin = _Kinematics(cfg.robot) if cfg.ik else None
        self.n_joints = len(self.kin.joints) if self.kin else 6
        n_ctx = 0 if self.contexts is None else self.contexts.shape[1]
        self.n_obs = N_STATE + self.n_joints + 1 + n_ctx
        self.observation_space = gym.spaces.Box(-OBS_LIMIT, OBS_LIMIT, (self.n_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (N_ACT,), np.float32)
        self.scale = np.r_[[cfg.max_step_m] * 3, np.radians([cfg.max_tilt_deg, cfg.max_yaw_deg])]
        self.scene_index = 0
        self.last_poses = np.zeros((0, 7))
        self.last_contact = False
        self._start_q: dict[int, np.ndarray] = {}

    def copy(self) -> TileEnv:
        """Another environment over the same scenes, reward and contexts (its own pybullet client)."""
        return TileEnv(self.scenes, self.reward_fn, self.contexts, self.cfg)

    # -- helpers ----------------------------------------------------------------------------
    def _bounds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Workspace (lo, hi) of the state [x, y, z, tilt, yaw] in scene k: the box around the
        start and the target cell's centre grown by `half_width_m` along x and y."""
        sc, cfg = self.scenes[k], self.cfg
        c, p = C.cell_center(*sc.target)[:2], np.asarray(sc.start, float)[:2]
        lo_xy, hi_xy = np.minimum(c, p) - cfg.half_width_m, np.maximum(c, p) + cfg.half_width_m
        lo = np.r_[lo_xy, C.GRID_Z - cfg.below_m, -np.radians(cfg.max_tilt_abs_deg), -np.radians(cfg.max_yaw_abs_deg)]
        hi = np.r_[hi_xy, C.GRID_Z + cfg.above_m, np.radians(cfg.max_tilt_abs_deg), np.radians(cfg.max_yaw_abs_deg)]
        return lo, hi

    def _joints(self, state: np.ndarray, q: np.ndarray, iters: int = 20) -> np.ndarray:
        if self.kin is None:
            return q
        return self.kin.solve(C.tool_from_tile(state_pose(state)), q, iters)

    def _obs(self) -> np.ndarray:
        s = self.state
        centre = np.r_[C.cell_center(1.0, 0.0)[:2], C.GRID_Z - 0.3]
        parts = [(s[:3] - centre) / POS_SCALE, s[3:] / (np.pi / 4)]
        if self.kin is not None:
            parts.append(2 * (self.q - self.kin.lo) / (self.kin.hi - self.kin.lo) - 1)
        else:
            parts.append(np.zeros(self.n_joints))
        parts.append([self.k / (self.cfg.frames - 1)])
        if self.contexts is not None:
            parts.append(self.contexts[self.scene_index])
        return np.clip(np.concatenate(parts), -OBS_LIMIT, OBS_LIMIT).astype(np.float32)

    def _contacts(self, k: int, poses: np.ndarray) -> np.ndarray:
        """(n,) bool: the tile at `poses` (n, 7) touches a box of scene k (landing excepted)."""
        lo, hi = C.tile_aabb(poses)
        near = ((lo.min(0) <= self._box_hi[k]) & (hi.max(0) >= self._box_lo[k])).all(axis=1)
        if not near.any():      # exact test only against boxes the swept AABB reaches
            return np.zeros(len(poses), bool)
        boxes = [b for b, m in zip(self.boxes[k], near) if m]
        hit = C.tile_overlaps(poses, boxes).any(axis=1)
        if hit.any():
            hit &= ~C.in_landing_zone(self.cells[k], poses)
        return hit

    def pose(self) -> np.ndarray:
        """The tile's pose now, (7,)."""
        return state_pose(self.state)

    # -- gymnasium --------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """options {'scene': k} picks scene k; else one is drawn (seeded by `seed`)."""
        super().reset(seed=seed)
        if options and "scene" in options:
            self.scene_index = int(options["scene"])
        else:
            self.scene_index = int(self.np_random.integers(len(self.scenes)))
        sc = self.scenes[self.scene_index]
        self.state = np.r_[np.asarray(sc.start, float), 0.0, 0.0]
        self.k = 0
        if self.scene_index not in self._start_q:
            q = self.kin.home if self.kin else np.zeros(self.n_joints)
            for _ in range(3):
                q = self._joints(self.state, q, iters=100)
            self._start_q[self.scene_index] = q
        self.q = self._start_q[self.scene_index].copy()
        self._poses = [self.pose()]
        self.contact = False
        return self._obs(), {"scene": self.scene_index, "tile_pose": self._poses[0]}

    def step(self, action):
        cfg, k = self.cfg, self.scene_index
        a = np.clip(np.asarray(action, float), -1.0, 1.0)
        lo, hi = self._bounds(k)
        delta = a * self.scale
        if cfg.action_frame == "tile":
            r = C._rotations(tile_quat(self.state[3], self.state[4]))
            delta[:3] = r @ delta[:3]
        new = np.clip(self.state + delta, lo, hi)
        d = new - self.state
        n = int(max(1, np.ceil(np.abs(d[:3]).max() / cfg.sub_step_m),
                    np.ceil(np.degrees(np.abs(d[3:])).max() / cfg.sub_step_deg)))
        sub = self.state + np.linspace(1.0 / n, 1.0, n)[:, None] * d
        poses = state_pose(sub)
        hit = self._contacts(k, poses)
        if hit.any():
            new = sub[int(np.argmax(hit))]
            self.contact = True
        self.state = new
        self.k += 1
        self.q = self._joints(self.state, self.q)
        pose = self.pose()
        self._poses.append(pose)
        reward = float(self.reward_fn(k, self.k, pose))
        last = self.cfg.frames - 1
        terminated = self.contact or self.k >= last
        if self.contact:   # the frames not reached are scored with the frozen pose
            for j in range(self.k + 1, last + 1):
                reward += float(self.reward_fn(k, j, pose))
                self._poses.append(pose)
        info = {"scene": k, "tile_pose": pose, "contact": self.contact}
        if terminated:
            self.last_poses = np.array(self._poses)
            self.last_contact = self.contact
            info["final_distance"] = pose_distance(pose, np.r_[rest_center(self.scenes[k]), 0.0, 0.0, 0.0, 1.0])
            info["success"] = bool(not self.contact and C.in_landing_zone(self.cells[k], pose[None])[0])
            info["episode_poses"] = self.last_poses
        return self._obs(), reward, bool(terminated), False, info

    def close(self):
        if self.kin is not None:
            self.kin.close()
            self.kin = None
