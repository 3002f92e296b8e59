"""train-2d's data: images and annotations of annotated logs, decoded once, and the boxes the
2D net crops (the annotated machine box, the whole image, the keypoints' box).

The estimator (estimator.py) trains and infers on them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose import train_core as T
from cbtools.pose.estimates import read_keypoints
from cbtools.pose.hourglass import crops

K = len(C.KEYPOINTS)
IMAGE_TOPICS = (C.TOPIC_IMAGE, C.TOPIC_IMAGE_COMPRESSED)
IMAGE_ENCODINGS = ("rgb8", "bgr8", "mono8")
MIN_IMAGE_SIDE = 16
"""Smallest width or height, px, of an image the 2D net takes (collect-excavator's least)."""
MAX_HELD_BYTES = 16 << 30
"""Most bytes of decoded images train-2d holds (3,600 256-px images are 0.7 GB)."""


# ----------------------------------------------------------------------------- images

def image_topic(reader, needed_by: str) -> str:
    """The camera image topic of a log (raw first); BadInput if it has none."""
    for t in IMAGE_TOPICS:
        if t in reader.topics():
            return t
    raise BadInput(f"{reader.path}: no images (no {C.TOPIC_IMAGE} or {C.TOPIC_IMAGE_COMPRESSED}); "
                   f"{needed_by} needs a log with camera images")


def rgb(msg, where: str, needed_by: str) -> np.ndarray:
    """(H, W, 3) uint8 of an Image (rgb8, bgr8, mono8) or CompressedImage; BadInput for one
    that does not decode or is smaller than MIN_IMAGE_SIDE."""
    img = M.decode_image(msg, where, IMAGE_ENCODINGS)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    h, w = img.shape[:2]
    if min(h, w) < MIN_IMAGE_SIDE:
        raise BadInput(f"{where}: a {w}x{h} px image; {needed_by} needs images of at least "
                       f"{MIN_IMAGE_SIDE} px a side")
    return np.ascontiguousarray(img, dtype=np.uint8)


def whole_box(hw: tuple[int, int]) -> crops.Box:
    """The square box centred on the image that covers all of it."""
    h, w = hw
    return crops.Box((w - 1) / 2.0, (h - 1) / 2.0, float(max(h, w)))


def keypoint_box(xy: np.ndarray) -> np.ndarray | None:
    """(4,) bbox of the finite keypoints (K, 2), or None for fewer than two."""
    p = xy[np.isfinite(xy).all(axis=1)]
    if len(p) < 2:
        return None
    return np.array([p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()])


# ----------------------------------------------------------------------------- data

@dataclass
class Frames:
    """Annotated frames of one split, decoded."""

    images: list
    """(H, W, 3) uint8 each."""
    xy: np.ndarray
    """(N, K, 2) annotated px."""
    vis: np.ndarray
    """(N, K) uint8 VIS_*."""
    boxes: list
    """crops.Box of each frame: pad x the machine box (the keypoints' where it has none)."""

    def __len__(self) -> int:
        return len(self.images)

    def subset(self, n: int) -> Frames:
        """At most n frames, evenly spaced (a fixed choice, no chance)."""
        idx = np.unique(np.linspace(0, len(self) - 1, n).round().astype(int)) if n and len(self) else []
        return Frames([self.images[i] for i in idx], self.xy[idx], self.vis[idx],
                      [self.boxes[i] for i in idx])


def sane_box(b: np.ndarray | None, hw) -> bool:
    """A finite, ordered box that meets the image and is at most twice its longer side (an
    annotation's machine box always is; anything else would make the crop's blur unbounded)."""
    h, w = hw
    return b is not None and bool(np.isfinite(b).all()) and b[2] >= b[0] and b[3] >= b[1] \
        and b[2] >= -0.5 and b[3] >= -0.5 and b[0] <= w - 0.5 and b[1] <= h - 0.5 \
        and max(b[2] - b[0], b[3] - b[1]) <= 2 * max(h, w)


def annotated_box(bbox: np.ndarray, xy: np.ndarray, vis: np.ndarray, hw, pad: float) -> crops.Box | None:
    """pad x the annotated machine box, else pad x the box of the keypoints inside the image;
    None where neither is a sane box."""
    if sane_box(bbox, hw):
        return crops.crop_box(bbox, hw, pad)
    kb = keypoint_box(np.where((vis != C.VIS_OUTSIDE)[:, None], xy, np.nan))
    return crops.crop_box(kb, hw, pad) if sane_box(kb, hw) else None


def read_frames(paths, pad: float, eval_frames: int, progress=lambda it, **kw: it):
    """(train Frames, held-out Frames of at most eval_frames) of annotated logs."""
    plan = []
    for path in paths:
        from cbtools.log import LogReader

        with LogReader(path) as r:
            kp = read_keypoints(r, C.TOPIC_KEYPOINTS_2D, 2, required=False)
            if kp is None:
                raise BadInput(f"{path}: has no {C.TOPIC_KEYPOINTS_2D} (cbtools_msgs/msg/Keypoints2D); "
                               "train-2d needs an annotated log (cbtools annotate)")
            plan.append((path, image_topic(r, "train-2d"), kp))
    n_val = sum(int(kp.is_val.sum()) for _, _, kp in plan)
    keep_val = set(np.unique(np.linspace(0, n_val - 1, min(eval_frames, n_val)).round().astype(int))) \
        if n_val and eval_frames else set()
    splits = {False: ([], [], [], []), True: ([], [], [], [])}
    seen_val = held = 0
    for path, topic, kp in plan:
        from cbtools.log import LogReader

        val_rank = np.cumsum(kp.is_val) - 1 + seen_val
        seen_val += int(kp.is_val.sum())
        with LogReader(path) as r:
            for m in progress(r.messages(topic), description="train-2d: decoding", unit="frame",
                              total=next((c.count for c in r.channels() if c.topic == topic), None)):
                row = int(kp.index_of(np.array([m.log_time_ns]))[0])
                if row < 0:
                    continue
                val = bool(kp.is_val[row])
                if val and int(val_rank[row]) not in keep_val:
                    continue
                here = M.where(path, topic, m.log_time_ns)
                img = rgb(m.msg, here, "train-2d")
                held += img.nbytes
                if held > MAX_HELD_BYTES:
                    raise BadInput(f"{here}: the decoded images pass {MAX_HELD_BYTES >> 30} GiB "
                                   "(MAX_HELD_BYTES), which train-2d holds in memory; train on "
                                   "fewer or smaller images")
                box = annotated_box(kp.bbox[row], kp.xy[row], kp.visibility[row], img.shape[:2], pad)
                images, xy, vis, boxes = splits[val]
                images.append(img)
                xy.append(kp.xy[row])
                vis.append(kp.visibility[row])
                boxes.append(box or whole_box(img.shape[:2]))
    out = []
    for val in (False, True):
        images, xy, vis, boxes = splits[val]
        out.append(Frames(images, np.asarray(xy, np.float64).reshape(-1, K, 2),
                          np.asarray(vis, np.uint8).reshape(-1, K), boxes))
    if not len(out[0]):
        raise BadInput(f"{', '.join(str(p) for p in paths)}: no training-split frames (every "
                       f"{C.TOPIC_KEYPOINTS_2D} with an image has is_validation true); train-2d "
                       "needs frames with is_validation false")
    return out[0], out[1]


def fit_normalization(images) -> T.Normalization:
    """Per-channel mean and std of the training images, values / 255 (every 4th pixel)."""
    px = np.concatenate([im[::4, ::4].reshape(-1, 3) for im in images]).astype(np.float64) / 255.0
    return T.Normalization.fit(px, axis=0)


def box_calibration(frames: Frames) -> dict:
    """How the machine box relates to the keypoints' box on the training split (medians):
    side ratio and centre offset in keypoint-box sides; the second pass uses them."""
    ratio, off = [], []
    for xy, vis, box in zip(frames.xy, frames.vis, frames.boxes):
        kb = keypoint_box(np.where((vis != C.VIS_OUTSIDE)[:, None], xy, np.nan))
        if kb is None:
            continue
        side = max(kb[2] - kb[0], kb[3] - kb[1]) + 1.0
        ratio.append(box.side / side)
        off.append([(box.cx - (kb[0] + kb[2]) / 2) / side, (box.cy - (kb[1] + kb[3]) / 2) / side])
    if not ratio:
        return {"ratio": 1.25, "offset": [0.0, 0.0]}
    return {"ratio": float(np.median(ratio)), "offset": np.median(np.array(off), axis=0).tolist()}
