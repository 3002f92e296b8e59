"""A small deterministic log holding every standard type (tests, docs, `make demo` fallback)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from cbtools.log.writer import LogWriter, Provenance, stamp

JOINTS = ["A1", "A2", "A3", "A4", "A5", "A6"]


def _quat_z(yaw: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def write_standard_sample(path: Path, *, n: int = 20, rate_hz: float = 10.0,
                          force: bool = False) -> Path:
    """`n` samples of JointState, PoseStamped, TF, Imu, Image, CompressedImage, CameraInfo,
    String; all on one clock starting at 1 s."""
    from PIL import Image

    prov = Provenance(stage="sample", params={"n": n, "rate_hz": rate_hz})
    with LogWriter(path, provenance=prov, force=force) as w:
        for i in range(n):
            t = 1_000_000_000 + int(i * 1e9 / rate_hz)
            hdr = {"stamp": stamp(t), "frame_id": "world"}
            q = np.sin(np.arange(6) * 0.3 + i * 0.1)
            w.write("/joint_states", "sensor_msgs/msg/JointState",
                    {"header": {"stamp": stamp(t), "frame_id": ""}, "name": JOINTS,
                     "position": q, "velocity": np.cos(q), "effort": []}, t)
            w.write("/tool/pose", "geometry_msgs/msg/PoseStamped",
                    {"header": hdr, "pose": {"position": {"x": 0.1 * i, "y": 0.0, "z": 1.0},
                                             "orientation": _quat_z(0.05 * i)}}, t)
            w.write("/tf", "tf2_msgs/msg/TFMessage", {"transforms": [
                {"header": hdr, "child_frame_id": "tool0",
                 "transform": {"translation": {"x": 0.1 * i, "y": 0.0, "z": 1.0},
                               "rotation": _quat_z(0.05 * i)}},
                {"header": hdr, "child_frame_id": "camera_optical",
                 "transform": {"translation": {"x": 2.0, "y": 0.0, "z": 1.5},
                               "rotation": {"x": -0.5, "y": 0.5, "z": -0.5, "w": 0.5}}}]}, t)
            w.write("/imu", "sensor_msgs/msg/Imu",
                    {"header": {"stamp": stamp(t), "frame_id": "tool0"},
                     "orientation": _quat_z(0.05 * i), "orientation_covariance": [0.0] * 9,
                     "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.5},
                     "angular_velocity_covariance": [0.0] * 9,
                     "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.81},
                     "linear_acceleration_covariance": [0.0] * 9}, t)
            img = np.zeros((12, 16, 3), np.uint8)
            img[:, : (i % 16) + 1] = (200, 80, 20)
            cam_hdr = {"stamp": stamp(t), "frame_id": "camera_optical"}
            w.write("/camera/image", "sensor_msgs/msg/Image",
                    {"header": cam_hdr, "height": 12, "width": 16, "encoding": "rgb8",
                     "is_bigendian": 0, "step": 48, "data": img.tobytes()}, t)
            buf = io.BytesIO()
            Image.fromarray(img).save(buf, format="PNG")
            w.write("/camera/image/compressed", "sensor_msgs/msg/CompressedImage",
                    {"header": cam_hdr, "format": "png", "data": buf.getvalue()}, t)
            w.write("/camera/camera_info", "sensor_msgs/msg/CameraInfo",
                    {"header": cam_hdr, "height": 12, "width": 16, "distortion_model": "plumb_bob",
                     "d": [0.0] * 5, "k": [20.0, 0, 8, 0, 20.0, 6, 0, 0, 1],
                     "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1],
                     "p": [20.0, 0, 8, 0, 0, 20.0, 6, 0, 0, 0, 1, 0]}, t)
            w.write("/status", "std_msgs/msg/String", {"data": f"sample {i}"}, t)
        w.attach("config.json", b'{"sample": true}', "application/json")
    return path
