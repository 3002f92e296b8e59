"""Adapter: a collected (or annotated) log -> the §2.6.3 occlusion-protocol log.

Per repeat 16 frames are kept; their images at the image-occluded points get the bucket
area covered by a mean-colour rectangle; IMU messages inside the sensor-missing windows are
dropped; everything else (joint truth, TF, keypoints) is copied unchanged, and one
OcclusionEvent per point records what was hidden.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose.annotate.logio import RigLabels, keypoints_optical
from cbtools.pose.occlude.occlude import bucket_rect, fill_rect, imu_gaps, protocol, select_points
from cbtools.sim.camera import project

FRAME_TOPICS = {C.TOPIC_IMAGE, C.TOPIC_IMAGE_COMPRESSED, C.TOPIC_CAMERA_INFO, C.TOPIC_DEPTH,
                C.TOPIC_SEGMENTATION, C.TOPIC_TF, C.TOPIC_CAPTURE, C.TOPIC_KEYPOINTS_2D,
                C.TOPIC_KEYPOINTS_3D}
"""Topics with one message per frame at the trigger's log time."""
BUCKET_KEYPOINTS = [C.KEYPOINTS.index("stick_bucket"), C.KEYPOINTS.index("bucket_tip")]


def _image_topic(reader) -> str:
    topics = [t for t in (C.TOPIC_IMAGE, C.TOPIC_IMAGE_COMPRESSED) if t in reader.topics()]
    if not topics:
        raise BadInput(f"{reader.path}: no image topic; expected {C.TOPIC_IMAGE} or "
                       f"{C.TOPIC_IMAGE_COMPRESSED}")
    return topics[0]


def _plan(reader, n_points: int):
    """Selected frames per repeat: {t_ns: (run, point, imu_missing, occluded)}, IMU gaps, skipped."""
    reader.require(C.TOPIC_CAPTURE, M.CAPTURE)
    by_run: dict[int, list[int]] = defaultdict(list)
    for m in reader.messages(C.TOPIC_CAPTURE):
        by_run[int(m.msg.run)].append(m.log_time_ns)
    if not by_run:
        raise BadInput(f"{reader.path}: {C.TOPIC_CAPTURE} is empty; nothing to occlude")
    imu_missing, occluded = protocol(n_points)
    points, gaps, skipped = {}, [], []
    for run, times in sorted(by_run.items()):
        times = sorted(times)
        try:
            idx = select_points(len(times), n_points)
        except ValueError:
            skipped.append(run)
            continue
        sel = np.array(times)[idx]
        for p, t in enumerate(sel):
            points[int(t)] = (run, p + 1, bool(imu_missing[p]), bool(occluded[p]))
        gaps += [(int(a), int(b)) for a, b in imu_gaps(sel.astype(np.float64), imu_missing)]
    if not points:
        raise BadInput(f"{reader.path}: no repeat has the {n_points} frames the protocol needs "
                       f"(runs have {', '.join(str(len(v)) for v in by_run.values())})")
    return points, gaps, skipped


def _mean_colour(reader, topic: str, progress) -> np.ndarray:
    total, n = np.zeros(3), 0
    for m in progress(reader.messages(topic), description="occlude: mean colour", unit="image"):
        img = M.decode_image(m.msg, M.where(reader.path, topic, m.log_time_ns), M.RGB_ENCODINGS)
        img = img.reshape(-1, 3)
        total += img.sum(axis=0)
        n += len(img)
    return np.round(total / max(n, 1)).astype(np.uint8)


def _rect(frame: dict, labels: RigLabels | None, margin: float, shape, path, t: int,
          image_topic: str):
    """The bucket's rectangle in the image of the frame at log time t (image size ``shape``)."""
    uv = np.full((0, 2), np.nan)
    if C.TOPIC_TF in frame and C.TOPIC_CAMERA_INFO in frame:
        info_at = M.where(path, C.TOPIC_CAMERA_INFO, t)
        width, height, P = M.camera_model(frame[C.TOPIC_CAMERA_INFO], info_at)
        if (height, width) != tuple(shape):
            raise BadInput(f"{info_at}: width x height is {width}x{height} px but {image_topic} "
                           f"is {shape[1]}x{shape[0]}")
        pts = keypoints_optical(frame[C.TOPIC_TF], M.where(path, C.TOPIC_TF, t))
        uv, _ = project(P, pts[BUCKET_KEYPOINTS])
    elif C.TOPIC_KEYPOINTS_2D in frame:
        k = frame[C.TOPIC_KEYPOINTS_2D]
        x, y = np.asarray(k.x, dtype=np.float64), np.asarray(k.y, dtype=np.float64)
        if not len(x) == len(y) == len(C.KEYPOINTS):
            raise BadInput(f"{M.where(path, C.TOPIC_KEYPOINTS_2D, t)}: x and y have {len(x)} and "
                           f"{len(y)} values, expected {len(C.KEYPOINTS)} ({', '.join(C.KEYPOINTS)})")
        uv = np.column_stack([x, y])[BUCKET_KEYPOINTS]
    mask = np.zeros(shape, dtype=bool)
    if labels is not None and C.TOPIC_SEGMENTATION in frame:
        seg_at = M.where(path, C.TOPIC_SEGMENTATION, t)
        seg = M.decode_image(frame[C.TOPIC_SEGMENTATION], seg_at, M.LABEL_ENCODINGS)
        M.check_image_size(seg, shape[1], shape[0], seg_at, image_topic)
        mask = np.isin(seg, labels.bucket_ids)
    return bucket_rect(mask, uv, margin)


def occlude_log(reader, w, n_points: int, margin: float, progress) -> dict:
    image_topic = _image_topic(reader)
    points, gaps, skipped = _plan(reader, n_points)
    labels = RigLabels(reader) if C.TOPIC_LABELS in reader.topics() else None
    fill = _mean_colour(reader, image_topic, progress)
    schemas = reader._summary.schemas  # the input's own definitions, for verbatim copies
    out_ids: dict[int, int] = {}
    imu_topics = set(reader.topics(C.TOPIC_IMU_PREFIX + "*"))
    gap_arr = np.array(gaps, dtype=np.int64).reshape(-1, 2)
    buffered: list = []
    stats = {"repeats": len({r for r, *_ in points.values()}), "points": len(points),
             "images_occluded": 0, "imu_dropped": 0, "skipped_runs": len(skipped)}

    def out_channel(channel):
        cid = out_ids.get(channel.id)
        if cid is None:
            s = schemas[channel.schema_id]
            cid = out_ids[channel.id] = w.raw_channel(channel.topic, s.name, s.data.decode())
        return cid

    def flush():
        if not buffered:
            return
        t = buffered[0][1].log_time
        run, point, imu_missing, occluded = points[t]
        frame = {ch.topic: M.decode_raw(reader, ch, msg) for ch, msg in buffered}
        rect = None
        for ch, msg in buffered:
            data = msg.data
            if ch.topic == image_topic and occluded:
                img = M.decode_image(frame[ch.topic], M.where(reader.path, ch.topic, t), M.RGB_ENCODINGS)
                rect = _rect(frame, labels, margin, img.shape[:2], reader.path, t, ch.topic)
                if rect is not None:
                    img = fill_rect(img, rect, fill)
                    stats["images_occluded"] += 1
                fmt = "raw" if ch.topic == C.TOPIC_IMAGE else frame[ch.topic].format
                data = reader.codec(ch.id).encode(M.rgb_message(img, t, fmt)[2])
            w.write_raw(out_channel(ch), data, msg.log_time, msg.publish_time)
        gap = next(((a, b) for a, b in gap_arr if a <= t <= b), (0, 0)) if imu_missing else (0, 0)
        w.write(C.TOPIC_OCCLUSION, M.OCCLUSION, {
            "header": M.header(t, C.CAMERA_OPTICAL_FRAME), "run": run, "point": point,
            "imu_missing": imu_missing, "image_occluded": occluded,
            "rect": rect if rect is not None else [-1, -1, -1, -1], "fill": fill,
            "imu_gap_start": M.stamp(gap[0]), "imu_gap_end": M.stamp(gap[1])}, log_time_ns=t)
        buffered.clear()

    for channel, message in progress(reader.raw_messages(), description="occlude", unit="message"):
        t = message.log_time
        if buffered and t != buffered[0][1].log_time:
            flush()
        if channel.topic in FRAME_TOPICS:
            if t in points:
                buffered.append((channel, message))
            continue
        if channel.topic in imu_topics and len(gap_arr) and \
                ((gap_arr[:, 0] <= t) & (t <= gap_arr[:, 1])).any():
            stats["imu_dropped"] += 1
            continue
        w.write_raw(out_channel(channel), message.data, t, message.publish_time)
    flush()
    for a in reader.attachments():
        w.attach(a.name, a.data, a.media_type, a.log_time_ns)
    return stats
