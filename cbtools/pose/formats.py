"""The annotation files of Appendix A: MPII-style (2D) and Human3.6M-style (3D), as JSON.

MPII-style (the ``mpii_annotations.json`` layout of the stacked-hourglass code): a list with
one record per image::

    {"img_paths": "r0000_t00.png", "img_width": 256, "img_height": 256,
     "joint_self": [[x, y, v], ...],   # px, v: 0 outside, 1 occluded, 2 visible; -1 if unknown
     "objpos": [x, y], "scale_provided": s, "isValidation": 0 | 1,
     "bbox": [x0, y0, x1, y1], "run": r, "stamp_ns": t, "dataset": "cbtools-excavator"}

joint order: cabin, boom_stick, stick_bucket, bucket_tip (``KEYPOINTS``).

H36M-style: one object of parallel lists — ``image``, ``image_train`` (bool), ``bbox``,
``camPose`` (X, Y, Z, yaw, pitch, roll), ``Y2d`` (Xc, Yc, Xbo, Ybo, Xs, Ys, Xbu, Ybu),
``Y3d`` (per keypoint u, v px and depth m), ``Y3d_camera`` (per keypoint x, y, z m, optical).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from cbtools.errors import BadInput
from cbtools.pose.constants import KEYPOINTS

REQUIRED = ("img_paths", "joint_self", "objpos", "scale_provided")


def _num(v: float) -> float:
    v = float(v)
    return v if math.isfinite(v) else -1.0


def mpii_record(image: str, width: int, height: int, uv, vis, objpos, scale: float, bbox,
                is_val: bool, run: int, stamp_ns: int, dataset: str) -> dict:
    return {"img_paths": image, "img_width": int(width), "img_height": int(height),
            "joint_self": [[_num(u), _num(v), int(s)] for (u, v), s in zip(uv, vis)],
            "objpos": [_num(objpos[0]), _num(objpos[1])], "scale_provided": _num(scale),
            "isValidation": int(bool(is_val)), "bbox": [_num(b) for b in bbox], "run": int(run),
            "stamp_ns": int(stamp_ns), "dataset": dataset}


def h36m_file(rows: list[dict]) -> dict:
    """rows: dicts with image, train, bbox, cam_pose, uv (K, 2), xyz (K, 3)."""
    out = {"keypoints": list(KEYPOINTS), "image": [], "image_train": [], "bbox": [],
           "camPose": [], "Y2d": [], "Y3d": [], "Y3d_camera": []}
    for r in rows:
        out["image"].append(r["image"])
        out["image_train"].append(bool(r["train"]))
        out["bbox"].append([_num(b) for b in r["bbox"]])
        out["camPose"].append([_num(v) for v in r["cam_pose"]])
        out["Y2d"].append([_num(v) for uv in r["uv"] for v in uv])
        out["Y3d"].append([_num(v) for uv, p in zip(r["uv"], r["xyz"]) for v in (*uv, p[2])])
        out["Y3d_camera"].append([_num(v) for p in r["xyz"] for v in p])
    return out


def to_json(obj) -> bytes:
    return json.dumps(obj, indent=1, allow_nan=False).encode()


def parse_mpii(path: Path) -> list[dict]:
    """Read and check an MPII-style file; BadInput names the record and field that is wrong."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise BadInput(f"{path}: annotation file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BadInput(f"{path}: annotation file is not valid JSON ({exc})") from None
    if isinstance(data, dict) and isinstance(data.get("annotations"), list):
        data = data["annotations"]
    if not isinstance(data, list) or not data:
        raise BadInput(f"{path}: expected a non-empty JSON list of MPII-style records "
                       "(img_paths, joint_self, objpos, scale_provided)")
    k = len(KEYPOINTS)
    out = []
    for i, rec in enumerate(data):
        where = f"{path}: record {i}"
        if not isinstance(rec, dict):
            raise BadInput(f"{where} is not an object")
        for f in REQUIRED:
            if f not in rec:
                raise BadInput(f"{where} ({rec.get('img_paths', '?')}) lacks '{f}'")
        joints = rec["joint_self"]
        if not isinstance(joints, list) or len(joints) != k:
            n = len(joints) if isinstance(joints, list) else "no"
            raise BadInput(f"{where} ({rec['img_paths']}): joint_self has {n} joints, expected "
                           f"{k} ({', '.join(KEYPOINTS)})")
        try:
            pts = [(float(j[0]), float(j[1]), int(j[2])) for j in joints]
            objpos = (float(rec["objpos"][0]), float(rec["objpos"][1]))
            scale = float(rec["scale_provided"])
        except (TypeError, ValueError, IndexError, KeyError):
            raise BadInput(f"{where} ({rec['img_paths']}): joint_self must be [[x, y, v], ...], "
                           "objpos [x, y] and scale_provided a number") from None
        if any(v not in (0, 1, 2) for _, _, v in pts):
            raise BadInput(f"{where} ({rec['img_paths']}): visibility must be 0, 1 or 2")
        out.append({**rec, "joint_self": pts, "objpos": objpos, "scale_provided": scale})
    return out
