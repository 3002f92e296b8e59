"""Rerun drawings of the pose-dataset types: skeletons over the camera image, 3D keypoints,
occlusion rectangles. Images, camera info, TF and IMU plots come from Rerun's MCAP loader
(entity path = topic), so the overlays are logged under the image's own entity."""

from __future__ import annotations

import numpy as np

from cbtools.pose.constants import (KEYPOINTS, SKELETON, TOPIC_IMAGE, VIS_OCCLUDED,
                                    VIS_OUTSIDE, VIS_VISIBLE)
from cbtools.view.registry import renderer

COLOURS = {VIS_VISIBLE: (40, 220, 60), VIS_OCCLUDED: (255, 60, 40), VIS_OUTSIDE: (150, 150, 150)}
"""Visible green, occluded red (outside-the-image keypoints are not drawn)."""


def _vis(msg) -> np.ndarray:
    v = msg.visibility
    return np.frombuffer(bytes(v), dtype=np.uint8) if not isinstance(v, np.ndarray) else v.astype(np.uint8)


@renderer("cbtools_msgs/msg/Keypoints2D")
def draw_keypoints2d(rr, entity: str, msg, log_time_ns: int) -> None:
    """Keypoints coloured by visibility, bones and the bbox, over the image they annotate."""
    base = (msg.image_topic or TOPIC_IMAGE).rstrip("/") + "/annotation"
    vis = _vis(msg)
    # Rerun puts the centre of pixel (0, 0) at (0.5, 0.5); cbtools (ROS) at (0, 0).
    xy = np.column_stack([np.asarray(msg.x), np.asarray(msg.y)]) + 0.5
    shown = (vis != VIS_OUTSIDE) & np.isfinite(xy).all(axis=1)
    rr.log(base + "/keypoints", rr.Points2D(
        xy[shown], colors=[COLOURS[int(v)] for v in vis[shown]], radii=2.5,
        labels=[f"{n} ({'visible' if v == VIS_VISIBLE else 'occluded'})"
                for n, v in zip(np.array(msg.names)[shown], vis[shown])]))
    idx = {k: i for i, k in enumerate(msg.names)}
    bones = [[xy[idx[a]], xy[idx[b]]] for a, b in SKELETON
             if a in idx and b in idx and shown[idx[a]] and shown[idx[b]]]
    rr.log(base + "/skeleton", rr.LineStrips2D(bones, colors=(255, 255, 255), radii=1.0))
    b = np.asarray(msg.bbox, dtype=np.float64)
    if np.isfinite(b).all():
        rr.log(base + "/bbox", rr.Boxes2D(mins=b[:2], sizes=b[2:] - b[:2] + 1.0, colors=(60, 160, 255),
                                          labels=f"scale {msg.scale:.2f}"))


@renderer("cbtools_msgs/msg/Keypoints3D")
def draw_keypoints3d(rr, entity: str, msg, log_time_ns: int) -> None:
    """Keypoints and bones in the camera optical frame (m)."""
    p = np.column_stack([np.asarray(msg.x), np.asarray(msg.y), np.asarray(msg.z)])
    rr.log(entity + "/keypoints", rr.Points3D(p, labels=list(msg.names), radii=0.05))
    idx = {k: i for i, k in enumerate(msg.names)}
    rr.log(entity + "/skeleton", rr.LineStrips3D(
        [[p[idx[a]], p[idx[b]]] for a, b in SKELETON if a in idx and b in idx]))


@renderer("cbtools_msgs/msg/OcclusionEvent")
def draw_occlusion(rr, entity: str, msg, log_time_ns: int) -> None:
    """The covered rectangle and what the protocol hid at this point."""
    hidden = [w for w, f in (("IMU missing", msg.imu_missing), ("bucket covered", msg.image_occluded)) if f]
    rr.log(entity + "/status", rr.TextLog(f"point {msg.point}: " + (", ".join(hidden) or "clear")))
    x0, y0, x1, y1 = (int(v) for v in msg.rect)
    if x0 >= 0:
        rr.log(TOPIC_IMAGE + "/occlusion", rr.Boxes2D(mins=[x0, y0], sizes=[x1 - x0 + 1, y1 - y0 + 1],
                                                      colors=(255, 0, 255)))
    else:
        rr.log(TOPIC_IMAGE + "/occlusion", rr.Clear(recursive=False))


def _imu_frames() -> dict[str, str]:
    """IMU frame -> body (cabin, boom, stick, bucket) for every rig."""
    from cbtools.sim.excavator import MACHINES, make_rig

    out = {}
    for m in MACHINES:
        out.update({frame: body for body, frame in make_rig(m).imu_frames.items()})
    return out


_IMU_FRAMES: dict[str, str] = {}
PLOTS = "/plots/imu_vs_truth"


def _angles(q) -> tuple[float, float]:
    """world_q_body (x, y, z, w) -> (yaw, pitch) in degrees (ZYX)."""
    from scipy.spatial.transform import Rotation

    yaw, pitch, _ = Rotation.from_quat(q).as_euler("ZYX", degrees=True)
    return float(yaw), float(pitch)


@renderer("sensor_msgs/msg/Imu", topics="/imu/*")
def draw_imu_angles(rr, entity: str, msg, log_time_ns: int) -> None:
    """Yaw and pitch of a rig IMU's orientation output, beside the truth from /tf."""
    if not _IMU_FRAMES:
        _IMU_FRAMES.update(_imu_frames())
    body = _IMU_FRAMES.get(msg.header.frame_id)
    if body is None:
        return
    o = msg.orientation
    yaw, pitch = _angles([o.x, o.y, o.z, o.w])
    rr.log(f"{PLOTS}/{body}/yaw/imu", rr.Scalars(yaw))
    rr.log(f"{PLOTS}/{body}/pitch/imu", rr.Scalars(pitch))


@renderer("tf2_msgs/msg/TFMessage")
def draw_truth_angles(rr, entity: str, msg, log_time_ns: int) -> None:
    """Truth yaw and pitch of every IMU-carrying link, at each trigger of a pose log."""
    from scipy.spatial.transform import Rotation

    if not any(ts.child_frame_id == KEYPOINTS[0] for ts in msg.transforms):
        return  # not a pose-dataset TF tree
    if not _IMU_FRAMES:
        _IMU_FRAMES.update(_imu_frames())
    edges = {ts.child_frame_id: ts for ts in msg.transforms}
    for frame, body in _IMU_FRAMES.items():
        if frame not in edges:
            continue
        R, f = Rotation.identity(), frame
        while f in edges:
            r = edges[f].transform.rotation
            R = Rotation.from_quat([r.x, r.y, r.z, r.w]) * R
            f = edges[f].header.frame_id
        yaw, pitch = _angles(R.as_quat())
        rr.log(f"{PLOTS}/{body}/yaw/truth", rr.Scalars(yaw))
        rr.log(f"{PLOTS}/{body}/pitch/truth", rr.Scalars(pitch))
