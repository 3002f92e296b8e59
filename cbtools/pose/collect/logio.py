"""Adapter: a planned and rendered collection -> the messages of the collect-excavator log."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose.collect.collect import Plan, RunPlan, camera_frames
from cbtools.pose.collect.imu import ImuParams, ImuSamples
from cbtools.sim.camera import campose_from_pose
from cbtools.sim.excavator import SCENE_LABELS, Rig


def ns(t_s) -> int:
    return int(round(float(t_s) * 1e9))


def labels_message(rig: Rig) -> dict:
    part = {frame: body for body, frame in rig.imu_frames.items()}
    ids = list(range(1, len(rig.links) + 1)) + sorted(SCENE_LABELS)
    names = list(rig.links) + [SCENE_LABELS[i] for i in sorted(SCENE_LABELS)]
    parts = [part.get(n, "machine") for n in rig.links] + [SCENE_LABELS[i] for i in sorted(SCENE_LABELS)]
    return {"machine": rig.name, "ids": np.array(ids, dtype=np.uint8), "names": names, "parts": parts}


class StreamWriter:
    """Writes the continuous streams (encoders, IMUs) up to a time, so the log stays in order."""

    def __init__(self, w, rig: Rig, joints: tuple[np.ndarray, dict, dict],
                 imus: dict[str, ImuSamples], params: ImuParams):
        self.w, self.rig = w, rig
        self.jt, self.jq, self.jv = joints
        self.names = list(self.jq)
        cov = (params.attitude_noise ** 2, params.gyro_noise ** 2 * params.rate_hz,
               params.accel_noise ** 2 * params.rate_hz)
        self.imus = {}
        for body, s in imus.items():
            k = np.flatnonzero(s.valid)
            t = np.round(s.t[k] * 1e9).astype(np.int64)
            data = M.imu_records(rig.imu_frames[body], t, s.orientation[k], s.gyro[k], s.accel[k], *cov)
            self.imus[body] = (t, data, w.channel(C.imu_topic(body), M.IMU))
        self.j_i = 0
        self.imu_i = dict.fromkeys(imus, 0)
        self.count = {"joint_states": 0, "imu": 0}

    def until(self, t_s: float) -> None:
        """Write every sample with time < t_s (and the trigger-time encoder sample at t_s)."""
        w = self.w
        while self.j_i < len(self.jt) and self.jt[self.j_i] <= t_s + 1e-12:
            k, t = self.j_i, ns(self.jt[self.j_i])
            w.write(C.TOPIC_JOINTS, M.JOINT_STATE, {
                "header": M.header(t, ""), "name": self.names,
                "position": np.array([self.jq[n][k] for n in self.names]),
                "velocity": np.array([self.jv[n][k] for n in self.names])}, log_time_ns=t)
            self.j_i += 1
            self.count["joint_states"] += 1
        end = ns(t_s)
        for body, (t, data, cid) in self.imus.items():
            i = self.imu_i[body]
            while i < len(t) and t[i] < end:
                w.write_raw(cid, data[i], int(t[i]))
                i += 1
            self.count["imu"] += i - self.imu_i[body]
            self.imu_i[body] = i


def write_collection(w, rig: Rig, plan: Plan, rendered: Iterable[tuple[RunPlan, list]],
                     streams: StreamWriter, image_format: str, user_poses) -> dict:
    """Write labels, then per trigger image/depth/labels/camera info/TF/capture, in time order."""
    w.write(C.TOPIC_LABELS, M.LABELS, labels_message(rig), log_time_ns=0)
    parents = rig.parents()
    machine_ids = np.arange(1, len(rig.links) + 1)
    n_frames = 0
    for run, frames in rendered:
        cam = camera_frames(rig, run)
        cam_parents = {C.CAMERA_FRAME: C.WORLD_FRAME, C.CAMERA_OPTICAL_FRAME: C.CAMERA_FRAME}
        if rig.camera_arm is not None and run.scene.cam_arm_joints is not None:
            cam_parents = {**rig.camera_arm.parents(), **cam_parents}
            if run.user_pose is None:
                cam_parents[C.CAMERA_FRAME] = rig.camera_arm.prefix + "tool0"
        if run.user_pose is not None and not any(np.isin(f[2], machine_ids).any() for f in frames):
            pose = ",".join(f"{v:g}" for v in user_poses[run.user_pose])
            raise BadInput(f"--camera-pose {pose} sees nothing of the {rig.name}: none of the "
                           f"{len(frames)} images of run {run.run} shows a machine pixel")
        world = rig.fk(run.joints)
        cam_pose = campose_from_pose(run.world_T_camera)
        for i, (rgb, depth, labels) in enumerate(frames):
            t_s = run.trigger_t[i]
            streams.until(t_s)
            t = ns(t_s)
            topic, schema, msg = M.rgb_message(rgb, t, image_format)
            w.write(topic, schema, msg, log_time_ns=t)
            w.write(C.TOPIC_CAMERA_INFO, M.CAMERA_INFO,
                    plan.cam.camera_info(M.stamp(t), C.CAMERA_OPTICAL_FRAME), log_time_ns=t)
            w.write(C.TOPIC_DEPTH, M.IMAGE, M.depth_message(depth, t), log_time_ns=t)
            w.write(C.TOPIC_SEGMENTATION, M.IMAGE, M.labels_message(labels, t), log_time_ns=t)
            frame_T = {k: v[i] for k, v in world.items()}
            frame_T.update(cam)
            w.write(C.TOPIC_TF, M.TF, M.tf_message(frame_T, {**parents, **cam_parents}, t),
                    log_time_ns=t)
            w.write(C.TOPIC_CAPTURE, M.CAPTURE, {
                "header": M.header(t, C.CAMERA_OPTICAL_FRAME), "run": run.run, "trigger": i,
                "task": run.phases[i], "camera_mode": run.camera_mode, "cam_pose": cam_pose,
                "image_name": f"r{run.run:04d}_t{i:02d}.png"}, log_time_ns=t)
            n_frames += 1
    streams.until(plan.t_end + 1.0)
    return {"frames": n_frames, "runs": len(plan.runs), **streams.count}
