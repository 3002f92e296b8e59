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
import math
import sys
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose.checks import human_bytes
from cbtools.pose.formats import display, parse_mpii, read_text_file

IMAGE_SUFFIXES = {".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg"}
PIL_FORMATS = {"PNG": "png", "JPEG": "jpeg"}
IMU_COLUMNS = ("t", "imu", "qx", "qy", "qz", "qw", "wx", "wy", "wz", "ax", "ay", "az")
START_NS = 1_000_000_000
MAX_T_S = (2 ** 63 - 1) / 1e9
"""Latest IMU CSV time, s (log times are int64 ns)."""
QUATERNION_TOLERANCE = 0.01
"""How far an IMU orientation quaternion's norm may be from 1 (as tf2 allows)."""


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def _listing(folder: Path) -> tuple[list[tuple[Path, int]], list[tuple[str, str]]]:
    """(image files with their sizes, [(name, reason)] refused unread) of the folder.

    Nothing is read through a symbolic link that leads out of the folder; only regular
    files are read (no FIFOs or devices); files over MAX_IMAGE_FILE_BYTES are refused.
    """
    root = folder.resolve()
    files, refused = [], []
    entries = []
    try:
        for p in folder.iterdir():  # counted as listed: a huge folder is not listed whole
            if p.suffix.lower() in IMAGE_SUFFIXES:
                entries.append(p)
                if len(entries) > C.MAX_IMPORT_IMAGES:
                    raise BadInput(f"{folder}: more than {C.MAX_IMPORT_IMAGES:,} image files, "
                                   "the limit (MAX_IMPORT_IMAGES); import it in parts")
    except OSError as exc:
        raise BadInput(f"{folder}: the folder cannot be listed ({exc.strerror or exc})") from None
    entries.sort()
    for p in entries:
        if p.is_symlink():
            try:
                target = p.resolve(strict=True)
            except (OSError, RuntimeError):
                refused.append((p.name, "is a broken symbolic link"))
                continue
            if not _inside(target, root):
                refused.append((p.name, "is a symbolic link to a file outside the folder; "
                                        "not read"))
                continue
        try:
            st = p.stat()
        except OSError as exc:
            refused.append((p.name, f"cannot be read ({exc.strerror or exc})"))
            continue
        if not p.is_file():
            refused.append((p.name, "is not a regular file"))
        elif st.st_size > C.MAX_IMAGE_FILE_BYTES:
            refused.append((p.name, f"is {human_bytes(st.st_size)}, more than the "
                                    f"{human_bytes(C.MAX_IMAGE_FILE_BYTES)} limit "
                                    "(MAX_IMAGE_FILE_BYTES)"))
        else:
            files.append((p, st.st_size))
    return files, refused


def _check_image(path: Path, rec: dict) -> tuple[str | None, tuple[int, int], str]:
    """(reason to skip or None, (width, height), format png|jpeg)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})", (0, 0), ""
    try:
        with M.read_image(data) as im:
            w, h = im.size
            fmt = PIL_FORMATS[im.format]
    except M.ImageError as exc:
        return f"cannot be read as an image: {exc}", (0, 0), ""
    want = (rec.get("img_width"), rec.get("img_height"))
    if None not in want and (int(want[0]), int(want[1])) != (w, h):
        return f"is {w}x{h} px but its annotation says {int(want[0])}x{int(want[1])}", (w, h), fmt
    for name, (x, y, v) in zip(C.KEYPOINTS, rec["joint_self"]):
        if v != C.VIS_OUTSIDE and not (-0.5 <= x < w - 0.5 and -0.5 <= y < h - 0.5):
            return (f"keypoint {name} ({x:g}, {y:g}) is marked {'visible' if v == 2 else 'occluded'} "
                    f"but lies outside the {w}x{h} image"), (w, h), fmt
    return None, (w, h), fmt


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
            "objpos": np.asarray(rec["objpos"], dtype=np.float64), "scale": float(rec["scale_provided"]),
            "score": M.truth_score(pts)}


def read_imu_csv(path: Path) -> list[tuple[int, str, list[float]]]:
    """(t_ns, imu, [qx..az]) rows of an IMU CSV; BadInput names the line that is wrong.

    t in s (0..MAX_T_S), imu one of IMU_BODIES, qx..az finite, (qx, qy, qz, qw) a unit
    quaternion; blank lines are ignored.
    """
    text = read_text_file(path, "IMU CSV")
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader, [])]
    except csv.Error as exc:
        raise BadInput(f"{path}: line {reader.line_num}: not valid CSV ({exc})") from None
    missing = [c for c in IMU_COLUMNS if c not in header]
    if missing:
        raise BadInput(f"{path}: IMU CSV lacks column(s) {', '.join(missing)}; "
                       f"expected {','.join(IMU_COLUMNS)}")
    col = {c: header.index(c) for c in IMU_COLUMNS}
    out = []
    while True:
        try:
            row = next(reader, None)
        except csv.Error as exc:
            raise BadInput(f"{path}: line {reader.line_num}: not valid CSV ({exc})") from None
        if row is None:
            break
        where = f"{path}: line {reader.line_num}"
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise BadInput(f"{where}: {len(row)} fields, expected {len(header)} ({','.join(header)})")
        body = row[col["imu"]].strip()
        if body not in C.IMU_BODIES:
            raise BadInput(f"{where}: imu {display(body)} is not one of {', '.join(C.IMU_BODIES)}")
        vals = {}
        for c in ("t",) + IMU_COLUMNS[2:]:
            try:
                vals[c] = float(row[col[c]])
            except ValueError:
                raise BadInput(f"{where}: {c} is {display(row[col[c]])}, expected a number") from None
            if not math.isfinite(vals[c]):
                raise BadInput(f"{where}: {c} is {row[col[c]].strip()}, expected a finite number")
        if not 0.0 <= vals["t"] <= MAX_T_S:
            raise BadInput(f"{where}: t is {vals['t']:g} s, expected 0..{MAX_T_S:.4g} s")
        q = np.array([vals[c] for c in ("qx", "qy", "qz", "qw")])
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > QUATERNION_TOLERANCE:
            raise BadInput(f"{where}: the quaternion (qx, qy, qz, qw) has norm {norm:g}, "
                           "expected a unit quaternion")
        out.append((int(round(vals["t"] * 1e9)), body, [vals[c] for c in IMU_COLUMNS[2:]]))
    return sorted(out, key=lambda r: r[0])


def _annotation_path(folder: Path, given: str) -> Path:
    """--annotations as given (the user named it), else FOLDER/annotations_mpii.json, which
    must not be a link leading out of the folder."""
    if given:
        return Path(given)
    path = folder / C.ATTACH_MPII
    if path.is_symlink():
        try:
            target = path.resolve(strict=True)
        except (OSError, RuntimeError):
            raise BadInput(f"{path}: annotation file is a broken symbolic link") from None
        if not _inside(target, folder.resolve()):
            raise BadInput(f"{path}: annotation file is a symbolic link to {target}, outside "
                           "the folder; pass it with --annotations to use it")
    return path


def import_folder(folder: Path, w, cfg) -> dict:
    if not folder.is_dir():
        raise BadInput(f"{folder}: expected a folder of images")
    files, refused = _listing(folder)
    if not files and not refused:
        raise BadInput(f"{folder}: no images (.png, .jpg, .jpeg) in the folder")
    total = sum(size for _, size in files)
    if total > C.MAX_OUTPUT_BYTES:
        raise BadInput(f"{folder}: its {len(files):,} images are {human_bytes(total)}, more than "
                       f"the {human_bytes(C.MAX_OUTPUT_BYTES)} a pose log may hold "
                       "(MAX_OUTPUT_BYTES); import it in parts")
    ann_path = _annotation_path(folder, cfg.annotations)
    records = parse_mpii(ann_path)
    by_name: dict[str, dict] = {}
    for i, rec in enumerate(records):
        name = Path(rec["img_paths"]).name
        if name in by_name:
            raise BadInput(f"{ann_path}: record {i}: image {display(name)} is annotated twice")
        by_name[name] = rec
    names = {p.name for p, _ in files} | {n for n, _ in refused}
    unknown = sorted(set(by_name) - names)
    if unknown:
        more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
        raise BadInput(f"{ann_path} does not match {folder}: it annotates image(s) the folder "
                       f"lacks: {', '.join(display(n) for n in unknown[:5])}{more}")
    imu_rows = read_imu_csv(Path(cfg.imu_csv)) if cfg.imu_csv else []
    skipped, kept = list(refused), []
    for path, _ in files:
        rec = by_name.get(path.name)
        if rec is None:
            skipped.append((path.name, "has no annotation record"))
            continue
        reason, size, fmt = _check_image(path, rec)
        if reason is not None:
            skipped.append((path.name, reason))
            continue
        kept.append((path, rec, size, fmt))
    skipped.sort()
    if not kept:
        name, reason = skipped[0]
        more = f" (and {len(skipped) - 1} more skipped)" if len(skipped) > 1 else ""
        raise BadInput(f"{folder}: every image was skipped, nothing to import: "
                       f"{display(name)} {reason}{more}")
    for name, reason in skipped:
        print(f"import-images: skipped {display(name)}: {reason}", file=sys.stderr)
    kept.sort(key=lambda k: (int(k[1].get("stamp_ns", 0)), k[0].name))
    for name, reason in skipped:
        w.write(C.TOPIC_IMPORT_SKIPPED, M.STRING, {"data": f"{display(name)}: {reason}"}, log_time_ns=0)
    events = [(int(rec.get("stamp_ns", START_NS + int(i * 1e9 / cfg.fps))), 0, i)
              for i, (_, rec, _, _) in enumerate(kept)]
    events += [(t, 1, j) for j, (t, _, _) in enumerate(imu_rows)]
    for t, kind, i in sorted(events):
        if kind == 1:
            _, body, v = imu_rows[i]
            w.write(C.imu_topic(body), M.IMU, M.imu_message(t, body, v[0:4], v[4:7], v[7:10], 0.0, 0.0, 0.0),
                    log_time_ns=t)
            continue
        path, rec, (wd, ht), fmt = kept[i]
        h = M.header(t, C.CAMERA_OPTICAL_FRAME)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise BadInput(f"{path}: the image cannot be read any more ({exc.strerror or exc}); "
                           "was the folder changed during the import?") from None
        w.write(C.TOPIC_IMAGE_COMPRESSED, M.COMPRESSED, {"header": h, "format": fmt,
                                                         "data": data}, log_time_ns=t)
        run = int(rec.get("run", 0))
        cam_pose = [float(v) for v in rec.get("camPose", [0.0] * 6)]
        w.write(C.TOPIC_CAPTURE, M.CAPTURE, {"header": h, "run": run, "trigger": i, "task": "",
                                             "camera_mode": "import", "cam_pose": cam_pose,
                                             "image_name": path.name}, log_time_ns=t)
        w.write(C.TOPIC_KEYPOINTS_2D, M.KP2D, {"header": h, "names": list(C.KEYPOINTS),
                                               **_keypoints(rec, wd, ht),
                                               "is_validation": bool(rec.get("isValidation", 0)),
                                               "run": run, "image_name": path.name,
                                               "image_topic": C.TOPIC_IMAGE_COMPRESSED}, log_time_ns=t)
    return {"images": len(kept), "skipped": len(skipped), "imu": len(imu_rows)}
