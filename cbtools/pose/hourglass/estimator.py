"""The 2D pose estimator of §2.4.1/§2.4.4 between logs: train-2d and infer-2d.

Training (``train``): the training split (``is_validation == false``) of annotated logs is
decoded once; every epoch each frame gives one augmented crop (augment.augment: scale,
rotation, colour) of the square box ``pad`` x the annotated machine box, or, for a share
``whole_image`` of the samples, of the whole image (the first pass of inference on
unannotated images sees such crops). The input is normalised with the per-channel mean and
std of the training images; the target is the Gaussian heatmap of Eq 2.1 (sigma 1 heatmap px)
and the loss is summed over every stack (intermediate supervision); RMSprop, lr 2e-4. After
every epoch the batch-norm statistics are recomputed with the current weights
(train_core.refresh_batchnorm) and up to ``eval_frames`` frames of each split are scored:
that is the learning curve, evaluation only; the last epoch's weights are the model.

Inference (``Estimator``): the crop is warped, the net's last stack decoded with DARK, and
heatmap px mapped back to the original image's px (crops.heatmap_to_crop, crop_to_image).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose import metrics
from cbtools.pose import train_core as T
from cbtools.pose.estimates import keypoints2d_estimate, read_keypoints
from cbtools.pose.hourglass import crops, heatmaps
from cbtools.pose.hourglass.augment import Augmentation, augment
from cbtools.pose.hourglass.data import (
    Frames,
    annotated_box,
    box_calibration,
    fit_normalization,
    image_topic,
    keypoint_box,
    rgb,
    whole_box,
)
from cbtools.pose.hourglass.net import PRESETS, StackedHourglass

K = len(C.KEYPOINTS)
TOPIC_LOSS, TOPIC_PCK = "/train/loss", "/train/pck"
TOPIC_VAL_LOSS, TOPIC_VAL_PCK = "/train/val_loss", "/train/val_pck"
EPOCH_NS = 1_000_000_000
"""Metric messages of epoch e are at log time e * EPOCH_NS (the epoch reads as seconds)."""
BN_FRAMES = 32
"""Fewest training frames the batch-norm statistics are recomputed over after each epoch."""
EXTRA_LIMITS = {"input_px": (16, 1024), "heatmap_px": (4, 256)}


# ----------------------------------------------------------------------------- crops

@dataclass(frozen=True)
class Geometry:
    """What turns an image into a network input and heatmaps back into image px."""

    input_px: int
    heatmap_px: int
    sigma: float
    norm: T.Normalization

    @property
    def fill(self) -> np.ndarray:
        """The training images' mean colour (0 after normalisation), 0..255."""
        return self.norm.mean * 255.0

    def tensor(self, crop: np.ndarray) -> np.ndarray:
        """(3, S, S) float32 normalised input of a (S, S, 3) 0..255 crop."""
        return ((crop / 255.0 - self.norm.mean) / self.norm.std).astype(np.float32).transpose(2, 0, 1)

    def crop(self, image: np.ndarray, box: crops.Box) -> tuple[np.ndarray, np.ndarray]:
        """(input (3, S, S), crop_T_image (3, 3)) without augmentation."""
        m = crops.crop_transform(box, self.input_px)
        return self.tensor(crops.warp_image(image, m, self.input_px, fill=self.fill)), m

    def target(self, kp_crop: np.ndarray) -> np.ndarray:
        """(K, Hm, Hm) Eq 2.1 targets of keypoints (K, 2) in crop px (none where NaN)."""
        hm = crops.crop_to_heatmap(kp_crop, self.input_px, self.heatmap_px)
        return heatmaps.render(hm, self.heatmap_px, self.sigma)

    def to_image(self, hm_xy: np.ndarray, crop_T_image: np.ndarray) -> np.ndarray:
        """Heatmap px (..., K, 2) of one crop -> original-image px."""
        return crops.crop_to_image(crops.heatmap_to_crop(hm_xy, self.input_px, self.heatmap_px),
                                   crop_T_image)


def predict(net, geo: Geometry, x: np.ndarray, ms, batch: int, device) -> tuple:
    """(xy (N, K, 2) image px, score (N, K), heatmaps (N, K, Hm, Hm)) of inputs x (N, 3, S, S)
    with their crop_T_image ms."""
    outs = []
    with torch.inference_mode():
        for i in range(0, len(x), batch):
            xb = _input(torch.from_numpy(np.ascontiguousarray(x[i:i + batch])), device)
            outs.append(net(xb)[:, -1].float().cpu().numpy())
    hm = np.concatenate(outs) if outs else np.zeros((0, K, geo.heatmap_px, geo.heatmap_px), np.float32)
    if hm.shape[-1] != geo.heatmap_px:
        raise BadInput(f"the model gives {hm.shape[-1]}-px heatmaps but its record says "
                       f"heatmap_px {geo.heatmap_px}")
    dec = heatmaps.decode(hm, "dark")
    xy = np.stack([geo.to_image(p, m) for p, m in zip(dec.points, ms)]) if len(hm) else np.zeros((0, K, 2))
    return xy, dec.score, hm


# ----------------------------------------------------------------------------- training

def pck(xy: np.ndarray, frames: Frames) -> float:
    """PCKb@0.5, %, of estimates (N, K, 2) against the frames' keypoints inside the image."""
    valid = frames.vis != C.VIS_OUTSIDE
    if not len(frames) or not valid.any():
        return float("nan")
    err = metrics.errors_px(xy, frames.xy)
    thr = metrics.pck_threshold(frames.xy)
    ok = valid & np.isfinite(thr)[:, None]
    correct = ok & (np.nan_to_num(err, nan=np.inf) <= thr[:, None])
    return float(correct.sum() * 100.0 / ok.sum()) if ok.any() else float("nan")


class Evaluation:
    """Un-augmented crops of a fixed set of frames, scored after each epoch."""

    def __init__(self, frames: Frames, geo: Geometry):
        self.frames, self.geo = frames, geo
        pairs = [geo.crop(im, b) for im, b in zip(frames.images, frames.boxes)]
        shape = (0, 3, geo.input_px, geo.input_px)
        self.x = np.stack([p[0] for p in pairs]) if pairs else np.zeros(shape, np.float32)
        self.ms = [p[1] for p in pairs]
        self.y = np.stack([geo.target(crops.image_to_crop(xy, m)) for xy, m in zip(frames.xy, self.ms)]) \
            if pairs else np.zeros((0, K, geo.heatmap_px, geo.heatmap_px), np.float32)

    def score(self, net, batch: int, device) -> tuple[float, float]:
        """(mean heatmap loss of the last stack, PCKb@0.5 %)."""
        if not len(self.frames):
            return float("nan"), float("nan")
        xy, _, hm = predict(net, self.geo, self.x, self.ms, batch, device)
        loss = float(((hm - self.y) ** 2).sum(axis=(1, 2, 3)).mean())
        return loss, pck(xy, self.frames)


def _batch(frames: Frames, idx, whole, geo: Geometry, rng, aug):
    xs, ys = [], []
    for i, w in zip(idx, whole):
        img = frames.images[i]
        box = whole_box(img.shape[:2]) if w else frames.boxes[i]
        crop, kp, _ = augment(img, frames.xy[i], box, geo.input_px, rng, aug, fill=geo.fill)
        xs.append(geo.tensor(crop))
        ys.append(geo.target(kp))
    return torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys))


def _device() -> torch.device:
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _input(x: torch.Tensor, device) -> torch.Tensor:
    """A batch in channels-last layout, which the net also uses: 1.5x (training) to 1.8x
    (inference) faster on the CPU than NCHW."""
    return x.to(device).contiguous(memory_format=torch.channels_last)


@dataclass
class Trained:
    net: StackedHourglass
    arch: dict
    extra: dict
    history: list
    """One dict per epoch: loss, pck, val_loss, val_pck."""
    images_per_s: float


def train(train_frames: Frames, val_frames: Frames, cfg, seed: int, progress=lambda it, **kw: it) -> Trained:
    """The stacked hourglass trained as the module docstring says; deterministic for the same
    frames, cfg (threads included) and seed on the CPU (cuDNN is set deterministic on a GPU,
    but nearest-upsampling's backward there adds with atomics, so GPU runs may differ in the
    last bits)."""
    preset = PRESETS[cfg.preset]
    arch = {"n_stacks": cfg.stacks or preset.n_stacks, "width": cfg.width or preset.width,
            "n_joints": K, "increase": preset.increase}
    geo = Geometry(preset.input_px, preset.heatmap_px, preset.sigma, fit_normalization(train_frames.images))
    device = _device()
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark = True, False
    try:
        torch.manual_seed(seed)
        rng = np.random.default_rng([seed, 2024])
        net = StackedHourglass(**arch).to(device, memory_format=torch.channels_last)
        opt = T.optimizer_2d(net, cfg.lr)
        aug = Augmentation()
        evals = (Evaluation(train_frames.subset(cfg.eval_frames), geo), Evaluation(val_frames, geo))
        # BN statistics of what inference sees: box crops and, as in training, whole images
        probe = train_frames.subset(max(cfg.eval_frames, BN_FRAMES))
        bn_x = np.stack([geo.crop(im, b)[0] for im, b in zip(probe.images, probe.boxes)] +
                        [geo.crop(im, whole_box(im.shape[:2]))[0] for im in probe.images[::4]])
        history, n, busy = [], len(train_frames), 0.0
        for _epoch in progress(range(1, cfg.epochs + 1), total=cfg.epochs, description="train-2d",
                               unit="epoch", postfix=lambda: history[-1] if history else {}):
            order = rng.permutation(n)
            whole = rng.random(n) < cfg.whole_image
            total, t0 = 0.0, time.perf_counter()
            for s in range(0, n, cfg.batch):
                x, y = _batch(train_frames, order[s:s + cfg.batch], whole[s:s + cfg.batch], geo, rng, aug)
                total += T.step_2d(net, opt, _input(x, device), y.to(device)) * len(x)
            busy += time.perf_counter() - t0
            T.refresh_batchnorm(net, (_input(torch.from_numpy(bn_x[i:i + cfg.batch]), device)
                                      for i in range(0, len(bn_x), cfg.batch)))
            (_, tr_pck), (v_loss, v_pck) = (e.score(net, cfg.batch, device) for e in evals)
            history.append({"loss": total / n, "pck": tr_pck, "val_loss": v_loss, "val_pck": v_pck})
    finally:
        torch.set_num_threads(threads)
    extra = {"preset": cfg.preset, "input_px": geo.input_px, "heatmap_px": geo.heatmap_px,
             "sigma": geo.sigma, "pad": cfg.pad, "keypoints": list(C.KEYPOINTS),
             "normalization": geo.norm.to_dict(), "decode": "dark",
             "keypoint_box": box_calibration(train_frames)}
    net = net.cpu().to(memory_format=torch.contiguous_format).eval()
    return Trained(net, arch, extra, history, n * cfg.epochs / max(busy, 1e-9))


def write_history(w, history) -> None:
    """Per epoch e, at log time e * EPOCH_NS, one sensor_msgs/JointState per metric, ``name``
    the metric and ``position`` its value: the standard type Rerun plots one curve per name
    of (score-pose logs its errors the same way)."""
    topics = {"loss": TOPIC_LOSS, "pck": TOPIC_PCK, "val_loss": TOPIC_VAL_LOSS, "val_pck": TOPIC_VAL_PCK}
    for e, h in enumerate(history, start=1):
        for key, topic in topics.items():
            msg = {"header": M.header(e * EPOCH_NS, ""), "name": [key], "position": [float(h[key])],
                   "velocity": [], "effort": []}
            w.write(topic, M.JOINT_STATE, msg, log_time_ns=e * EPOCH_NS)


# ----------------------------------------------------------------------------- inference

def geometry_of(model) -> Geometry:
    """The Geometry a model log's extra record describes; BadInput for one that is absent,
    out of range or for other keypoints."""
    ex, where = model.extra, f"{model.path}: record 'cbtools.model' field 'extra'"
    try:
        sizes = {k: ex[k] for k in EXTRA_LIMITS}
        norm = T.Normalization.from_dict(ex["normalization"])
        sigma = float(ex["sigma"])
        names = tuple(ex["keypoints"])
    except (KeyError, TypeError, ValueError) as e:
        raise BadInput(f"{where} lacks a valid input description ({e}); expected the output of train-2d") from None
    for k, (lo, hi) in EXTRA_LIMITS.items():
        v = sizes[k]
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise BadInput(f"{where}.{k} is {v!r}; expected an integer from {lo} to {hi}")
    depth = model.arch.get("depth", 4)
    if sizes["input_px"] != 4 * sizes["heatmap_px"] or sizes["heatmap_px"] < 2 ** depth:
        raise BadInput(f"{where}: input_px {sizes['input_px']} and heatmap_px {sizes['heatmap_px']} "
                       f"do not fit the net (input_px = 4 x heatmap_px, heatmap_px >= 2^depth = {2 ** depth})")
    if norm.mean.shape != (3,):
        raise BadInput(f"{where}.normalization has {norm.mean.size} channels; expected 3 (RGB)")
    if names != C.KEYPOINTS or model.arch.get("n_joints", 4) != K:
        raise BadInput(f"{where}: keypoints {', '.join(map(str, names))}; expected "
                       f"{', '.join(C.KEYPOINTS)}")
    return Geometry(sizes["input_px"], sizes["heatmap_px"], sigma, norm)


class Estimator:
    """Batched 2D estimates of images, in original-image px."""

    def __init__(self, model, batch: int = 16):
        self.geo = geometry_of(model)
        ex = model.extra
        try:
            self.pad = float(ex["pad"])
            cal = ex["keypoint_box"]
            self.ratio = float(cal["ratio"])
            self.offset = np.asarray(cal["offset"], dtype=np.float64).reshape(2)
            ok = 1.0 <= self.pad <= 4.0 and 0.1 <= self.ratio <= 10.0 and np.isfinite(self.offset).all()
        except (KeyError, TypeError, ValueError, IndexError):
            ok = False
        if not ok:
            raise BadInput(f"{model.path}: record 'cbtools.model' field 'extra' needs pad (1..4) and "
                           "keypoint_box (ratio 0.1..10, offset: 2 finite numbers), as train-2d writes")
        self.device = _device()
        self.net = model.build().to(self.device, memory_format=torch.channels_last).eval()
        self.batch = batch

    def run(self, images, boxes) -> tuple[np.ndarray, np.ndarray]:
        """(xy (N, K, 2) px, score (N, K)) of images (H, W, 3) each; a box None is estimated in
        two passes: the whole image, then pad x the machine box implied by its keypoints."""
        first = [b if b is not None else whole_box(im.shape[:2]) for im, b in zip(images, boxes)]
        xy, score = self._pass(images, first)
        redo = [i for i, b in enumerate(boxes) if b is None]
        second = [self.box_from(xy[i], images[i].shape[:2]) for i in redo]
        keep = [(i, b) for i, b in zip(redo, second) if b is not None]
        if keep:
            xy2, s2 = self._pass([images[i] for i, _ in keep], [b for _, b in keep])
            for j, (i, _) in enumerate(keep):
                xy[i], score[i] = xy2[j], s2[j]
        return xy, score

    def box_from(self, xy: np.ndarray, hw) -> crops.Box | None:
        kb = keypoint_box(xy)
        if kb is None:
            return None
        side = max(kb[2] - kb[0], kb[3] - kb[1]) + 1.0
        cx, cy = (kb[0] + kb[2]) / 2 + self.offset[0] * side, (kb[1] + kb[3]) / 2 + self.offset[1] * side
        return crops.Box(float(cx), float(cy), float(self.ratio * side))

    def _pass(self, images, boxes):
        pairs = [self.geo.crop(im, b) for im, b in zip(images, boxes)]
        x = np.stack([p[0] for p in pairs])
        xy, score, _ = predict(self.net, self.geo, x, [p[1] for p in pairs], self.batch, self.device)
        return xy, score


def _stamp(msg, t_ns: int) -> dict:
    h = getattr(msg, "header", None)
    try:
        return {"sec": int(h.stamp.sec), "nanosec": int(h.stamp.nanosec)}
    except (AttributeError, TypeError, ValueError):
        return M.stamp(t_ns)


def infer(model, images_path, w, cfg, progress=lambda it, **kw: it) -> dict:
    """One /pose2d/keypoints per image of the log at images_path, written to w."""
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    try:
        return _infer(model, images_path, w, cfg, progress)
    finally:
        torch.set_num_threads(threads)


def _infer(model, images_path, w, cfg, progress) -> dict:
    from cbtools.log import LogReader

    est = Estimator(model, cfg.batch)
    n = redone = 0
    busy = 0.0
    with LogReader(images_path) as r:
        topic = image_topic(r, "infer-2d")
        kp = read_keypoints(r, C.TOPIC_KEYPOINTS_2D, 2, required=False)
        pending = []

        def flush():
            nonlocal n, redone, busy
            t0 = time.perf_counter()
            boxes = [b for *_, b in pending]
            xy, score = est.run([p[2] for p in pending], boxes)
            busy += time.perf_counter() - t0
            for (t, stamp, _, row, _), p, s in zip(pending, xy, score):
                val, run = (bool(kp.is_val[row]), int(kp.run[row])) if row >= 0 else (False, 0)
                msg = keypoints2d_estimate(t, p, s, topic, val, run)
                msg["header"]["stamp"] = stamp
                w.write(C.TOPIC_POSE_2D, M.KP2D, msg, log_time_ns=t)
            n += len(pending)
            redone += sum(b is None for b in boxes)
            pending.clear()

        for m in progress(r.messages(topic), description="infer-2d", unit="frame",
                          total=next((c.count for c in r.channels() if c.topic == topic), None)):
            t = m.log_time_ns
            img = rgb(m.msg, M.where(images_path, topic, t), "infer-2d")
            row = int(kp.index_of(np.array([t]))[0]) if kp is not None else -1
            box = None
            if row >= 0 and cfg.crop == "auto":
                box = annotated_box(kp.bbox[row], kp.xy[row], kp.visibility[row], img.shape[:2], est.pad)
            pending.append((t, _stamp(m.msg, t), img, row, box))
            if len(pending) >= cfg.batch:
                flush()
        if pending:
            flush()
    if n == 0:
        raise BadInput(f"{images_path}: {topic} has no message; infer-2d needs images")
    return {"frames": n, "two_pass": redone, "frames_per_s": round(n / max(busy, 1e-9), 1)}
