"""import-images: a folder of a user's own annotated images (+ IMU CSV) -> a pose log.

The images are stored as they are (``CompressedImage``, png or jpeg bytes unchanged), each
with a ``Capture`` and a ``Keypoints2D`` from its MPII-style record. An image without a
record, that cannot be decoded, whose size differs from its record, or whose labelled
keypoints lie outside it is skipped, and every skip is reported (stderr and
``/import/skipped``). A record naming an image the folder lacks is a bad annotation file.
"""

from __future__ import annotations

import csv
import io
import sys
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose.formats import parse_mpii

IMAGE_SUFFIXES = {".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg"}
IMU_COLUMNS = ("t", "imu", "qx", "qy", "qz", "qw", "wx", "wy", "wz", "ax", "ay", "az")
START_NS = 1_000_000_000


def _check_image(path: Path, rec: dict) -> tuple[str | None, tuple[int, int]]:
    """(reason to skip or None, (width, height))."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(path.read_bytes())) as im:
            im.load()
            w, h = im.size
    except (UnidentifiedImageError, OSError) as exc:
        return f"cannot be read as an image ({exc})", (0, 0)
    want = (rec.get("img_width"), rec.get("img_height"))
    if None not in want and (int(want[0]), int(want[1])) != (w, h):
        return f"is {w}x{h} px but its annotation says {int(want[0])}x{int(want[1])}", (w, h)
    for name, (x, y, v) in zip(C.KEYPOINTS, rec["joint_self"]):
        if v != C.VIS_OUTSIDE and not (-0.5 <= x < w - 0.5 and -0.5 <= y < h - 0.5):
            return (f"keypoint {name} ({x:g}, {y:g}) is marked {'visible' if v == 2 else 'occluded'} "
                    f"but lies outside the {w}x{h} image"), (w, h)
    return None, (w, h)


def _keypoints(rec: dict, w: int, h: int) -> dict:
    pts = np.array([(x, y) for x, y, _ in rec["joint_self"]], dtype=np.float64)
    vis = np.array([v for *_, v in rec["joint_self"]], dtype=np.uint8)
    pts[vis == C.VIS_OUTSIDE] = np.nan
    if "bbox" in rec and len(rec["bbox"]) == 4 and min(rec["bbox"]) >= 0:
        bbox = np.asarray(rec["bbox"], dtype=np.float64)
    else:  # MPII has no box: the labelled keypoints, made scale * 200 px tall around objpos
        inside = np.isfinite(pts).all(axis=1)
        cx, cy = rec["objpos"]
        half = rec["scale_provided"] * C.SCALE_REFERENCE_PX / 2
        xs = list(pts[inside, 0]) + [cx]
        bbox = np.array([max(min(xs), 0), max(cy - half, 0), min(max(xs), w - 1), min(cy + half, h - 1)])
    return {"x": pts[:, 0], "y": pts[:, 1], "visibility": vis, "bbox": bbox,
            "objpos": np.asarray(rec["objpos"], dtype=np.float64), "scale": float(rec["scale_provided"])}


def read_imu_csv(path: Path) -> list[tuple[int, str, list[float]]]:
    """(t_ns, imu, [qx..az]) rows of an IMU CSV; BadInput names the line that is wrong."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
            header = rows[0].keys() if rows else []
    except FileNotFoundError:
        raise BadInput(f"{path}: IMU CSV not found") from None
    missing = [c for c in IMU_COLUMNS if c not in header]
    if missing:
        raise BadInput(f"{path}: IMU CSV lacks column(s) {', '.join(missing)}; "
                       f"expected {','.join(IMU_COLUMNS)}")
    out = []
    for i, row in enumerate(rows, start=2):
        if row["imu"] not in C.IMU_BODIES:
            raise BadInput(f"{path}: line {i}: imu '{row['imu']}' is not one of {', '.join(C.IMU_BODIES)}")
        try:
            vals = [float(row[c]) for c in IMU_COLUMNS[2:]]
            t_ns = int(round(float(row["t"]) * 1e9))
        except ValueError:
            raise BadInput(f"{path}: line {i}: t and qx..az must be numbers") from None
        out.append((t_ns, row["imu"], vals))
    return sorted(out, key=lambda r: r[0])


def import_folder(folder: Path, w, cfg) -> dict:
    if not folder.is_dir():
        raise BadInput(f"{folder}: expected a folder of images")
    ann_path = Path(cfg.annotations) if cfg.annotations else folder / C.ATTACH_MPII
    records = parse_mpii(ann_path)
    images = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not images:
        raise BadInput(f"{folder}: no images (.png, .jpg, .jpeg) in the folder")
    by_name: dict[str, dict] = {}
    for i, rec in enumerate(records):
        name = Path(str(rec["img_paths"])).name
        if name in by_name:
            raise BadInput(f"{ann_path}: record {i}: image {name} is annotated twice")
        by_name[name] = rec
    names = {p.name for p in images}
    unknown = sorted(set(by_name) - names)
    if unknown:
        more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
        raise BadInput(f"{ann_path} does not match {folder}: it annotates image(s) the folder "
                       f"lacks: {', '.join(unknown[:5])}{more}")
    imu_rows = read_imu_csv(Path(cfg.imu_csv)) if cfg.imu_csv else []
    skipped, kept = [], []
    for path in images:
        rec = by_name.get(path.name)
        reason = "has no annotation record" if rec is None else None
        size = (0, 0)
        if rec is not None:
            reason, size = _check_image(path, rec)
        if reason is not None:
            skipped.append((path.name, reason))
            continue
        kept.append((path, rec, size))
    for name, reason in skipped:
        print(f"import-images: skipped {name}: {reason}", file=sys.stderr)
    if not kept:
        raise BadInput(f"{folder}: every image was skipped; nothing to import")
    kept.sort(key=lambda k: (int(k[1].get("stamp_ns", 0)), k[0].name))
    for name, reason in skipped:
        w.write(C.TOPIC_IMPORT_SKIPPED, M.STRING, {"data": f"{name}: {reason}"}, log_time_ns=0)
    events = [(int(rec.get("stamp_ns", START_NS + int(i * 1e9 / cfg.fps))), 0, i)
              for i, (_, rec, _) in enumerate(kept)]
    events += [(t, 1, j) for j, (t, _, _) in enumerate(imu_rows)]
    for t, kind, i in sorted(events):
        if kind == 1:
            _, body, v = imu_rows[i]
            w.write(C.imu_topic(body), M.IMU, M.imu_message(t, body, v[0:4], v[4:7], v[7:10], 0.0, 0.0, 0.0),
                    log_time_ns=t)
            continue
        path, rec, (wd, ht) = kept[i]
        fmt = IMAGE_SUFFIXES[path.suffix.lower()]
        h = M.header(t, C.CAMERA_OPTICAL_FRAME)
        w.write(C.TOPIC_IMAGE_COMPRESSED, M.COMPRESSED, {"header": h, "format": fmt,
                                                         "data": path.read_bytes()}, log_time_ns=t)
        run = int(rec.get("run", 0))
        cam_pose = [float(v) for v in rec.get("camPose", [0.0] * 6)][:6]
        w.write(C.TOPIC_CAPTURE, M.CAPTURE, {"header": h, "run": run, "trigger": i, "task": "",
                                             "camera_mode": "import", "cam_pose": cam_pose,
                                             "image_name": path.name}, log_time_ns=t)
        w.write(C.TOPIC_KEYPOINTS_2D, M.KP2D, {"header": h, "names": list(C.KEYPOINTS),
                                               **_keypoints(rec, wd, ht),
                                               "is_validation": bool(rec.get("isValidation", 0)),
                                               "run": run, "image_name": path.name,
                                               "image_topic": C.TOPIC_IMAGE_COMPRESSED}, log_time_ns=t)
    return {"images": len(kept), "skipped": len(skipped), "imu": len(imu_rows)}
