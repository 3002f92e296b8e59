"""GC <-> ``cbtools_msgs/msg/GeneralizedCylinder`` (plain dicts for cbtools.log) and the
topic names of the align / gc / reproduce / refine stages.

API
---
gc_to_msg(gc, frame_id, stamp_ns, sample_period_ns, names) -> dict
gc_from_msg(msg) -> (GC, info)        info: frame_id, stamp_ns, sample_period_ns, demo_names
pose_msg(row, frame_id, t_ns) -> dict geometry_msgs/PoseStamped from an (x, y, z, qx, qy, qz, qw) row
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
from scipy.spatial.transform import Rotation

from cbtools.lfd.gc import GC, GCParams
from cbtools.log import stamp, to_ns

GC_TYPE = "cbtools_msgs/msg/GeneralizedCylinder"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
STRING_TYPE = "std_msgs/msg/String"
DEMO_TOPICS = "/demos/*/ee_pose"
ALIGNED_TOPICS = "/aligned/*/ee_pose"
GC_TOPIC = "/gc/cylinder"
TRAJECTORY_TOPIC = "/trajectory/ee_pose"
TRAJECTORY_GC_TOPIC = "/trajectory/gc"
TRAJECTORY_INFO_TOPIC = "/trajectory/info"
REFINE_GC_TOPIC = "/refine/gc"
REFINE_INFO_TOPIC = "/refine/result"


def aligned_topic(name: str) -> str:
    return f"/aligned/{name}/ee_pose"


def pose_msg(row: np.ndarray, frame_id: str, t_ns: int) -> dict:
    x, y, z, qx, qy, qz, qw = (float(v) for v in row)
    return {"header": {"stamp": stamp(t_ns), "frame_id": frame_id},
            "pose": {"position": {"x": x, "y": y, "z": z},
                     "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}


def _points(a: np.ndarray) -> list[dict]:
    return [{"x": x, "y": y, "z": z} for x, y, z in np.asarray(a, float).reshape(-1, 3).tolist()]


def _quats(a: np.ndarray) -> list[dict]:
    return [{"x": x, "y": y, "z": z, "w": w} for x, y, z, w in np.asarray(a, float).reshape(-1, 4).tolist()]


def _arr(items, keys) -> np.ndarray:
    return np.array([[getattr(it, k) for k in keys] for it in items], float).reshape(-1, len(keys))


def gc_to_msg(gc: GC, frame_id: str, stamp_ns: int, sample_period_ns: int,
              names: list[str]) -> dict:
    p = dataclasses.asdict(gc.params)
    return {
        "header": {"stamp": stamp(stamp_ns), "frame_id": frame_id},
        "sample_period_ns": int(sample_period_ns),
        "directrix": _points(gc.directrix),
        "frames": _quats(Rotation.from_matrix(gc.frames).as_quat()),
        "angles": np.asarray(gc.angles, float),
        "radii": np.asarray(gc.radii, float).ravel(),
        "boundaries": _points(gc.boundary()),
        "areas": np.asarray(gc.areas, float),
        "insertion_index": int(gc.insertion_index),
        "critical_indices": np.asarray(gc.critical_indices, np.uint32),
        "critical_orientations": _quats(gc.critical_orientations),
        "mean_orientations": _quats(gc.mean_orientations),
        "plane_point": _points(gc.plane_point)[0],
        "plane_normal": _points(gc.plane_normal)[0],
        "demo_names": list(names),
        "demos": np.asarray(gc.demos, float).ravel(),
        "section_points": np.asarray(gc.section_points, float).ravel(),
        "params_json": json.dumps(p, sort_keys=True),
    }


def gc_from_msg(msg) -> tuple[GC, dict]:
    """The GC a message holds (exactly what ``reproduce`` needs), and its header info."""
    directrix = _arr(msg.directrix, "xyz")
    n = len(directrix)
    angles = np.asarray(msg.angles, float)
    params = json.loads(msg.params_json) if msg.params_json else {}
    for k in ("object_size", "plane_axis"):
        if k in params:
            params[k] = tuple(params[k])
    demos = np.asarray(msg.demos, float).reshape(-1, n, 7)
    gc = GC(directrix=directrix,
            frames=Rotation.from_quat(_arr(msg.frames, "xyzw")).as_matrix(),
            angles=angles,
            radii=np.asarray(msg.radii, float).reshape(n, len(angles)),
            section_points=np.asarray(msg.section_points, float).reshape(len(demos), n, 3),
            areas=np.asarray(msg.areas, float),
            insertion_index=int(msg.insertion_index),
            critical_indices=np.asarray(msg.critical_indices, int),
            critical_orientations=_arr(msg.critical_orientations, "xyzw"),
            mean_orientations=_arr(msg.mean_orientations, "xyzw"),
            plane_point=_arr([msg.plane_point], "xyz")[0],
            plane_normal=_arr([msg.plane_normal], "xyz")[0],
            demos=demos, params=GCParams(**params))
    info = {"frame_id": msg.header.frame_id,
            "stamp_ns": to_ns(msg.header.stamp),
            "sample_period_ns": int(msg.sample_period_ns), "demo_names": list(msg.demo_names)}
    return gc, info
