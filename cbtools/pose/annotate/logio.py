"""Adapter: a collected log -> Keypoints2D/3D messages and the Appendix A annotation files."""

from __future__ import annotations

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import formats
from cbtools.pose import messages as M
from cbtools.pose.annotate.annotate import annotate_frame, split_runs
from cbtools.pose.tftree import TfTree
from cbtools.sim.excavator import make_rig

FRAME_TOPICS = (C.TOPIC_CAMERA_INFO, C.TOPIC_TF, C.TOPIC_DEPTH, C.TOPIC_SEGMENTATION, C.TOPIC_CAPTURE)
"""What annotate needs of every frame (all share the trigger's log time)."""


def check_collected(reader) -> None:
    """BadInput naming the first topic a collected log lacks or carries with the wrong type."""
    for topic, schema in ((C.TOPIC_CAMERA_INFO, M.CAMERA_INFO), (C.TOPIC_TF, M.TF),
                          (C.TOPIC_DEPTH, M.IMAGE), (C.TOPIC_SEGMENTATION, M.IMAGE),
                          (C.TOPIC_LABELS, M.LABELS), (C.TOPIC_CAPTURE, M.CAPTURE)):
        reader.require(topic, schema)


class RigLabels:
    """What the label image means for a rig: keypoint owners, machine ids, bucket ids."""

    def __init__(self, reader):
        first = next(iter(reader.messages(C.TOPIC_LABELS)), None)
        if first is None:
            raise BadInput(f"{reader.path}: {C.TOPIC_LABELS} has no message; expected the "
                           "segmentation labels of the collection")
        msg, here = first.msg, M.where(reader.path, C.TOPIC_LABELS, first.log_time_ns)
        try:
            self.rig = make_rig(msg.machine)
        except ValueError as exc:
            raise BadInput(f"{here}: {exc}") from None
        ids = np.frombuffer(bytes(msg.ids), dtype=np.uint8) if not isinstance(msg.ids, np.ndarray) else msg.ids
        if not len(ids) == len(msg.names) == len(msg.parts):
            raise BadInput(f"{here}: ids, names and parts have {len(ids)}, {len(msg.names)} and "
                           f"{len(msg.parts)} entries; expected one of each per label")
        by_name = dict(zip(msg.names, (int(i) for i in ids)))
        self.machine_ids = np.array([by_name[n] for n in self.rig.links if n in by_name])
        if not len(self.machine_ids):
            raise BadInput(f"{here}: names has none of the {self.rig.name}'s links "
                           f"({', '.join(self.rig.links[:3])}, ...)")
        self.bucket_ids = np.array([int(i) for i, p in zip(ids, msg.parts) if p == "bucket"])
        self.owners = [{by_name[o] for o in kp.owners if o in by_name} for kp in self.rig.keypoints]
        self.radius = np.array([kp.radius for kp in self.rig.keypoints])


def keypoints_optical(tf_msg, where: str) -> np.ndarray:
    """(K, 3) keypoints in the camera optical frame from one frame's TFMessage; BadInput
    starting with ``where`` (file, topic, time) for a broken or incomplete tree."""
    tree = TfTree(where)
    tree.add_message(tf_msg)
    pts = np.stack([tree.lookup(C.CAMERA_OPTICAL_FRAME, k)[:3, 3] for k in C.KEYPOINTS])
    if not np.isfinite(pts).all():
        raise BadInput(f"{where}: the keypoints in {C.CAMERA_OPTICAL_FRAME} are not finite "
                       "(translations too large to compose)")
    return pts


def annotate_one(frame: dict, labels: RigLabels, path, t: int):
    """Annotation of one frame (its FRAME_TOPICS messages at log time t) -> (annotation,
    capture, (width, height))."""
    info_at = M.where(path, C.TOPIC_CAMERA_INFO, t)
    width, height, P = M.camera_model(frame[C.TOPIC_CAMERA_INFO], info_at)
    depth_at, seg_at = M.where(path, C.TOPIC_DEPTH, t), M.where(path, C.TOPIC_SEGMENTATION, t)
    depth = M.decode_image(frame[C.TOPIC_DEPTH], depth_at, M.DEPTH_ENCODINGS).astype(np.float64) / 1000.0
    seg = M.decode_image(frame[C.TOPIC_SEGMENTATION], seg_at, M.LABEL_ENCODINGS)
    M.check_image_size(depth, width, height, depth_at, C.TOPIC_CAMERA_INFO)
    M.check_image_size(seg, width, height, seg_at, C.TOPIC_CAMERA_INFO)
    pts = keypoints_optical(frame[C.TOPIC_TF], M.where(path, C.TOPIC_TF, t))
    ann = annotate_frame(pts, P, depth, seg, labels.owners, labels.radius, labels.machine_ids)
    return ann, frame[C.TOPIC_CAPTURE], (width, height)


def annotate_log(reader, w, val_fraction: float, seed: int, passthrough: bool, progress) -> dict:
    """Copy (optionally) the input and add one Keypoints2D + Keypoints3D per frame."""
    check_collected(reader)
    labels = RigLabels(reader)
    runs = np.array([m.msg.run for m in reader.messages(C.TOPIC_CAPTURE)])
    if len(runs) == 0:
        raise BadInput(f"{reader.path}: {C.TOPIC_CAPTURE} has no frames to annotate")
    val_runs = split_runs(runs, val_fraction, np.random.default_rng([seed, 7]))
    image_topic = next((t for t in (C.TOPIC_IMAGE, C.TOPIC_IMAGE_COMPRESSED) if t in reader.topics()), "")
    schemas = reader._summary.schemas  # the input's own definitions, for verbatim copies
    out_ids: dict[int, int] = {}
    pending: dict[int, dict] = {}
    mpii, h36m = [], []
    counts = np.zeros(3, dtype=int)
    raw = reader.raw_messages(None if passthrough else list(FRAME_TOPICS))
    for channel, message in progress(raw, total=None, description="annotate", unit="message"):
        if passthrough and channel.topic not in (C.TOPIC_KEYPOINTS_2D, C.TOPIC_KEYPOINTS_3D):
            cid = out_ids.get(channel.id)
            if cid is None:
                s = schemas[channel.schema_id]
                cid = out_ids[channel.id] = w.raw_channel(channel.topic, s.name, s.data.decode())
            w.write_raw(cid, message.data, message.log_time, message.publish_time)
        if channel.topic not in FRAME_TOPICS:
            continue
        frame = pending.setdefault(message.log_time, {})
        frame[channel.topic] = M.decode_raw(reader, channel, message)
        if len(frame) < len(FRAME_TOPICS):
            continue
        del pending[message.log_time]
        t = message.log_time
        ann, cap, (width, height) = annotate_one(frame, labels, reader.path, t)
        is_val = int(cap.run) in val_runs
        w.write(C.TOPIC_KEYPOINTS_2D, M.KP2D,
                M.keypoints2d_message(t, ann, is_val, cap.run, cap.image_name, image_topic), log_time_ns=t)
        w.write(C.TOPIC_KEYPOINTS_3D, M.KP3D, M.keypoints3d_message(t, ann, is_val, cap.run), log_time_ns=t)
        counts += np.bincount(ann.visibility, minlength=3)[:3]
        mpii.append(formats.mpii_record(cap.image_name, width, height, ann.uv, ann.visibility,
                                        ann.objpos, ann.scale, ann.bbox, is_val, cap.run, t,
                                        f"cbtools-{labels.rig.name}"))
        h36m.append({"image": cap.image_name, "train": not is_val, "bbox": ann.bbox,
                     "cam_pose": list(cap.cam_pose), "uv": ann.uv, "xyz": ann.xyz})
    if pending:
        t, frame = next(iter(sorted(pending.items())))
        missing = [tp for tp in FRAME_TOPICS if tp not in frame]
        raise BadInput(f"{reader.path}: the frame at {t} ns has no {', '.join(missing)}")
    if passthrough:
        for a in reader.attachments():
            if a.name not in (C.ATTACH_MPII, C.ATTACH_H36M):
                w.attach(a.name, a.data, a.media_type, a.log_time_ns)
    w.attach(C.ATTACH_MPII, formats.to_json(mpii), C.MEDIA_JSON)
    w.attach(C.ATTACH_H36M, formats.to_json(formats.h36m_file(h36m)), C.MEDIA_JSON)
    n = len(mpii)
    return {"frames": n, "validation": int(sum(r["isValidation"] for r in mpii)),
            "visible": int(counts[2]), "occluded": int(counts[1]), "outside": int(counts[0])}
