"""The fast dataset collection of §2.5 in simulation: plan runs, render shards, sample truth.

A *run* is one camera pose: the machine performs one work cycle while the camera, triggered
by the same controller, fires at ``triggers`` evenly spaced instants; then the camera moves
(the machine repositions during that gap) and the next run starts. Runs are independent
shards: each is fixed by (seed, run index), so rendering them on 1 or N processes gives the
same images. IMU and encoder streams run continuously on the one simulation clock.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from cbtools.pose.collect.imu import ImuParams, ImuSamples, simulate_imu
from cbtools.sim.camera import Pinhole, link_to_optical, pose_from_campose
from cbtools.sim.excavator import IMU_BODIES, Rig, make_rig
from cbtools.sim.excavator_scene import Scene, sample_camera, sample_scene
from cbtools.sim.excavator_tasks import MAX_CYCLE_S, Cycle, make_cycle

SIM_START_S = 1.0
"""Simulation time of the first run's start, s (log times are sim time in ns)."""
GAP_S = 3.0
"""Time between runs while the camera moves and the machine repositions, s."""
BYTES_PER_PIXEL = 3 + 2 + 1
"""Raw bytes per pixel of one frame: rgb8 image, 16UC1 depth, mono8 labels."""
FRAME_OVERHEAD_BYTES = 8192
"""Per frame, about: CameraInfo, TF of every link and keypoint, Capture, message records."""
IMU_SAMPLE_BYTES = 400
"""One sensor_msgs/Imu message with its MCAP record, about."""
JOINT_SAMPLE_BYTES = 400
"""One sensor_msgs/JointState message with its MCAP record, about."""


@dataclass(frozen=True)
class Estimate:
    """What a collection will cost, worked out before anything is planned or simulated."""

    runs: int
    sim_s: float        # simulated time, s (upper bound)
    samples: int        # encoder + IMU samples simulated (and held in memory)
    bytes: int          # uncompressed log size, about (upper bound)


def estimate_collection(frames: int, triggers: int, width: int, height: int,
                        joint_rate: float, imu_rate: float) -> Estimate:
    """Upper bounds of a collection's simulated time, stream samples and log bytes."""
    runs = -(-int(frames) // int(triggers))
    sim_s = SIM_START_S + runs * MAX_CYCLE_S + max(runs - 1, 0) * GAP_S + 0.5
    imu = sim_s * imu_rate * len(IMU_BODIES)
    joints = sim_s * joint_rate + frames
    size = frames * (width * height * BYTES_PER_PIXEL + FRAME_OVERHEAD_BYTES) \
        + imu * IMU_SAMPLE_BYTES + joints * JOINT_SAMPLE_BYTES
    return Estimate(runs, sim_s, int(imu + joints), int(size))


@dataclass(frozen=True)
class RunPlan:
    run: int
    start: float                      # s, sim time the run's cycle starts
    trigger_t: np.ndarray             # (n,) s, trigger instants
    phases: tuple[str, ...]           # (n,) dig | swing | unload
    joints: dict[str, np.ndarray]     # URDF joint -> (n,) rad at the triggers
    world_T_camera: np.ndarray        # (4, 4) world_T_camera_link
    camera_mode: str
    user_pose: int | None             # index of the --camera-pose used, if any
    scene: Scene


@dataclass(frozen=True)
class Plan:
    machine: str
    cam: Pinhole
    runs: tuple[RunPlan, ...]
    timeline: Cycle                   # semantic angles over the whole sim time
    t_end: float

    @property
    def frames(self) -> int:
        return sum(len(r.trigger_t) for r in self.runs)


def plan_collection(rig: Rig, cam: Pinhole, frames: int, triggers: int, modes: tuple[str, ...],
                    user_poses: tuple[tuple[float, ...], ...], randomize: bool,
                    repeat_task: bool, seed: int) -> Plan:
    """Every run's cycle, trigger times, camera pose and scene, drawn from ``seed``."""
    n_runs = -(-frames // triggers)
    runs, times, wps, phases = [], [], [], []
    t = SIM_START_S
    for r in range(n_runs):
        n = min(triggers, frames - r * triggers)
        cycle, dig_az, dump_az = make_cycle(rig.poses, np.random.default_rng([seed, 0 if repeat_task else r, 1]))
        rng = np.random.default_rng([seed, r, 2])
        if times:  # reposition smoothly from the previous run's last pose
            t += GAP_S
        trig = t + (np.arange(n) + 0.5) / triggers * cycle.duration
        joints = rig.joint_angles(cycle.sample(trig - t))
        kp = rig.keypoint_positions(joints)
        arm_q = None
        if user_poses:
            T, mode, up = pose_from_campose(user_poses[r % len(user_poses)]), "user", r % len(user_poses)
            if rig.camera_arm is not None:
                arm_q = {"A2": -np.pi / 2, "A3": np.pi / 2}
        else:
            mode, up = modes[r % len(modes)], None
            T, arm_q = sample_camera(rig, mode, rng, cam, kp)
        scene = sample_scene(rig, rng, randomize, dig_az, dump_az)
        if arm_q is not None:
            scene = replace(scene, cam_arm_joints=arm_q)
        runs.append(RunPlan(r, t, trig, tuple(cycle.phase(trig - t)), joints, T, mode, up, scene))
        times.append(cycle.times + t)
        wps.append(cycle.waypoints)
        phases += list(cycle.phases) + ["reposition"]
        t += cycle.duration
    timeline = Cycle(np.concatenate(times), np.concatenate(wps), tuple(phases[:-1]))
    return Plan(rig.name, cam, tuple(runs), timeline, t + 0.5)


def camera_frames(rig: Rig, run: RunPlan) -> dict[str, np.ndarray]:
    """world_T (4, 4) of the camera arm's links (lab rig), camera_link and camera_optical."""
    out = {}
    if rig.camera_arm is not None and run.scene.cam_arm_joints is not None:
        q = {k: np.array([v]) for k, v in run.scene.cam_arm_joints.items()}
        out.update({k: v[0] for k, v in rig.camera_arm.fk(q).items()})
    out["camera_link"] = run.world_T_camera
    out["camera_optical"] = link_to_optical(run.world_T_camera)
    return out


# -- rendering shards (one pybullet World per worker process) -------------------------------
_WORKER: dict = {}


def _world(machine: str, cam: Pinhole):
    """This process's rig and World for (machine, camera): made on its first shard, kept for
    the next ones (a pool process or a Ray worker renders many)."""
    from cbtools.sim.excavator_world import World

    if _WORKER.get("key") != (machine, cam):
        _close_world()
        rig = make_rig(machine)
        _WORKER.update(key=(machine, cam), rig=rig, world=World(rig, cam))
    return _WORKER["rig"], _WORKER["world"]


def _close_world() -> None:
    if "world" in _WORKER:
        _WORKER.pop("world").close()
    _WORKER.clear()


def _render_run(args) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """One shard: every frame of one run, (rgb, depth_m, labels) per trigger."""
    run, machine, cam = args
    rig, world = _world(machine, cam)
    world.set_scene(run.scene)
    T_opt = link_to_optical(run.world_T_camera)
    frames = rig.fk(run.joints)
    out = []
    for i in range(len(run.trigger_t)):
        world.set_joints({k: v[i] for k, v in run.joints.items()}, {k: v[i] for k, v in frames.items()})
        out.append(world.render(T_opt))
    return out


def render_runs(plan: Plan, workers: int = 1) -> Iterator[tuple[RunPlan, list]]:
    """(run, [(rgb, depth_m, labels), ...]) in run order; the runs are shards on the stage's
    executor (cbtools.pipeline.executors: `workers` forked processes unless it runs on Ray),
    streamed back one run at a time. The caller's progress bar is the one over the shards."""
    from cbtools.pipeline import executors

    ex = executors.current(workers, start_method="fork")
    try:
        shards = ex.map(_render_run, plan.runs, shared=(plan.machine, plan.cam), bar=False)
        yield from zip(plan.runs, shards)
    finally:
        _close_world()   # the World of this process, when it rendered here


# -- continuous truth: encoders and IMUs -----------------------------------------------------
def joint_stream(rig: Rig, plan: Plan, rate_hz: float) -> tuple[np.ndarray, dict, dict]:
    """Encoder samples at rate_hz plus every trigger instant: t (M,) s, positions, velocities."""
    t = np.arange(0.0, plan.t_end, 1.0 / rate_hz)
    t = np.unique(np.concatenate([t, *[r.trigger_t for r in plan.runs]]))
    h = 1e-4
    q = rig.joint_angles(plan.timeline.sample(t))
    qp = rig.joint_angles(plan.timeline.sample(t + h))
    qm = rig.joint_angles(plan.timeline.sample(t - h))
    vel = {k: (qp[k] - qm[k]) / (2 * h) for k in q}
    return t, q, vel


def imu_streams(rig: Rig, plan: Plan, params: ImuParams, seed: int,
                chunk: int = 20000) -> dict[str, ImuSamples]:
    """One simulated IMU per body in IMU_BODIES over the whole collection, seeded."""
    t = np.arange(0.0, plan.t_end, 1.0 / params.rate_hz)
    R = {b: np.empty((len(t), 3, 3)) for b in IMU_BODIES}
    p = {b: np.empty((len(t), 3)) for b in IMU_BODIES}
    for i in range(0, len(t), chunk):
        frames = rig.fk(rig.joint_angles(plan.timeline.sample(t[i:i + chunk])))
        for b in IMU_BODIES:
            T = frames[rig.imu_frames[b]]
            R[b][i:i + chunk], p[b][i:i + chunk] = T[:, :3, :3], T[:, :3, 3]
    return {b: simulate_imu(t, R[b], p[b], params, np.random.default_rng([seed, k, 3]))
            for k, b in enumerate(IMU_BODIES)}
