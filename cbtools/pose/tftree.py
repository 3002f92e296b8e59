"""A minimal TF tree: TransformStamped dicts/messages <-> 4x4 matrices, chain lookups."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def matrix_to_transform(T: np.ndarray) -> dict:
    """(4, 4) parent_T_child -> geometry_msgs/Transform dict."""
    q = Rotation.from_matrix(T[:3, :3]).as_quat()  # x, y, z, w
    return {"translation": {"x": float(T[0, 3]), "y": float(T[1, 3]), "z": float(T[2, 3])},
            "rotation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}}


def transform_to_matrix(tr) -> np.ndarray:
    """geometry_msgs/Transform (decoded message or dict) -> (4, 4)."""
    if isinstance(tr, dict):
        t, r = tr["translation"], tr["rotation"]
        xyz, quat = (t["x"], t["y"], t["z"]), (r["x"], r["y"], r["z"], r["w"])
    else:
        t, r = tr.translation, tr.rotation
        xyz, quat = (t.x, t.y, t.z), (r.x, r.y, r.z, r.w)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat).as_matrix()
    T[:3, 3] = xyz
    return T


class TfTree:
    """The transforms of one TFMessage (or several): child -> (parent, parent_T_child)."""

    def __init__(self):
        self.edges: dict[str, tuple[str, np.ndarray]] = {}

    def add_message(self, tf_msg) -> None:
        for ts in tf_msg.transforms:
            self.edges[ts.child_frame_id] = (ts.header.frame_id, transform_to_matrix(ts.transform))

    def root_T(self, frame: str) -> tuple[str, np.ndarray]:
        """(root frame, root_T_frame) following parents up from ``frame``."""
        T = np.eye(4)
        seen = set()
        while frame in self.edges:
            if frame in seen:
                raise ValueError(f"TF cycle through '{frame}'")
            seen.add(frame)
            parent, pT = self.edges[frame]
            T = pT @ T
            frame = parent
        return frame, T

    def lookup(self, target: str, source: str) -> np.ndarray:
        """target_T_source (4, 4); KeyError naming the frame if they are not connected."""
        for f in (target, source):
            if f not in self.edges and not any(p == f for p, _ in self.edges.values()):
                raise KeyError(f"frame '{f}' is not in the TF tree")
        r1, a = self.root_T(target)
        r2, b = self.root_T(source)
        if r1 != r2:
            raise KeyError(f"frames '{target}' and '{source}' are not connected in the TF tree")
        return np.linalg.inv(a) @ b
