"""Lifting (§2.4.2) and DNN fusion (§2.4.3, Fig 2.8): inputs, training and inference.

Inputs of both networks, per frame (K keypoints, cabin, boom_stick, stick_bucket, bucket_tip):

* vision ``x`` (3K): the 2D keypoints as normalised image coordinates ``((u - cx) / fx,
  (v - cy) / fy)`` through the frame's camera model (px when the log has none), standardised
  with the training split's mean and std, then the keypoint's score (0..1, not standardised).
  A missing keypoint (NaN) enters as 0 (the training mean) with score 0.
* IMU ``imu`` (4K, fusion only): the IMU pose, x, y, z m in the camera optical frame,
  standardised like the output (statistics of the training truth), so that "use the IMU" is
  the identity map (a missing keypoint: 0), then one presence flag per keypoint. A frame
  without any IMU keypoint masks the IMU branch (`net.LiftingNet`).
* IMU skip (fusion, ``Stats.skip``): the standardised IMU pose is also added to the output
  where present, so the net learns a correction to it, and the IMU presence flags are appended
  to the vision input (4K values), so the vision path knows whether the IMU pose is already in
  the output. On a 400-frame lab set this cut the held-out fused error from 220-322 mm to
  44-161 mm per keypoint (docs/pose_estimation.md).

Output (3K): x, y, z m of every keypoint in the camera optical frame, standardised with the
training split's statistics; the loss is Eq 2.2 on the standardised values. (Martinez et al.
predict root-relative poses; here the absolute pose is the product, and on a 400-frame lab set
root-relative outputs were no better: 576 vs 570 mm held-out.)

Training augments the 2D input every epoch from a seeded generator: Gaussian noise of
``noise_px``, keypoints dropped (NaN, score 0) with ``drop_p``, and keypoints displaced far
(by half the skeleton's extent) with a low score (< 0.3) with ``corrupt_p``, so that the net
learns to discount a low-score keypoint (a covered bucket); scores of kept keypoints are
scaled by U(0.7, 1). Fusion training also masks the whole IMU input of a frame with
``imu_drop_p`` and single IMU keypoints with ``drop_p``.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from cbtools.pose.estimates import K

CORRUPT_SCORE = 0.3
"""Highest score given to a displaced (corrupted) training keypoint."""


@dataclass(frozen=True)
class Augment:
    """Random changes of the 2D training input (and IMU drops for fusion)."""

    noise_px: float = 2.0
    drop_p: float = 0.05
    corrupt_p: float = 0.05
    imu_drop_p: float = 0.0


def normalized_uv(xy: np.ndarray, cams: np.ndarray | None) -> np.ndarray:
    """(N, K, 2) normalised image coordinates of px ``xy`` through ``cams`` (N, 4) fx, fy,
    cx, cy (rows of NaN: no camera -> px kept); ``cams`` None: px kept."""
    xy = np.asarray(xy, dtype=np.float64)
    if cams is None:
        return xy.copy()
    f, c = cams[:, None, :2], cams[:, None, 2:]
    has = np.isfinite(cams).all(axis=1)[:, None, None]
    return np.where(has, (xy - c) / np.where(has, f, 1.0), xy)


def augment_2d(xy: np.ndarray, score: np.ndarray, rng: np.random.Generator,
               aug: Augment) -> tuple[np.ndarray, np.ndarray]:
    """Noisy copies of 2D keypoints xy (N, K, 2) px and scores (N, K) (see module doc)."""
    n = len(xy)
    xy = xy + rng.normal(0.0, aug.noise_px, size=xy.shape) if aug.noise_px > 0 else xy.copy()
    score = score * rng.uniform(0.7, 1.0, size=score.shape)
    with np.errstate(invalid="ignore"):
        extent = np.nanmax(np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1), axis=(1, 2))
    extent = np.where(np.isfinite(extent), extent, 0.0)
    corrupt = rng.uniform(size=(n, K)) < aug.corrupt_p
    shift = rng.normal(0.0, 1.0, size=xy.shape) * (0.5 * extent)[:, None, None]
    xy = np.where(corrupt[..., None], xy + shift, xy)
    score = np.where(corrupt, rng.uniform(0.0, CORRUPT_SCORE, size=score.shape), score)
    drop = rng.uniform(size=(n, K)) < aug.drop_p
    xy = np.where(drop[..., None], np.nan, xy)
    score = np.where(drop | ~np.isfinite(xy).all(axis=2), 0.0, score)
    return xy, score


def vision_features(uvn: np.ndarray, score: np.ndarray, norm) -> np.ndarray:
    """(N, 3K) float32 net input from normalised coordinates (N, K, 2) and scores (N, K)."""
    z = norm.apply(uvn.reshape(len(uvn), 2 * K))
    ok = np.isfinite(z)
    z = np.where(ok, z, 0.0)
    s = np.where(np.isfinite(uvn).all(axis=2), np.clip(np.nan_to_num(score), 0.0, 1.0), 0.0)
    return np.concatenate([z, s], axis=1).astype(np.float32)


def imu_features(imu: np.ndarray, norm) -> tuple[np.ndarray, np.ndarray]:
    """(N, 4K) float32 IMU branch input from the IMU pose (N, K, 3) m (NaN missing), and the
    (N,) bool mask: at least one IMU keypoint present."""
    present = np.isfinite(imu).all(axis=2)
    z = norm.apply(imu.reshape(len(imu), 3 * K))
    z = np.where(np.repeat(present, 3, axis=1), z, 0.0)
    return (np.concatenate([z, present.astype(np.float64)], axis=1).astype(np.float32),
            present.any(axis=1))


@dataclass
class Samples:
    """One split's frames as arrays (all N long)."""

    xy: np.ndarray
    """(N, K, 2) px 2D input, NaN missing."""
    score: np.ndarray
    """(N, K) 2D score."""
    cams: np.ndarray | None
    """(N, 4) fx, fy, cx, cy px, or None (px inputs)."""
    xyz: np.ndarray | None = None
    """(N, K, 3) m truth (training), or None."""
    imu: np.ndarray | None = None
    """(N, K, 3) m IMU pose (fusion), NaN missing, or None."""

    def __len__(self) -> int:
        return len(self.xy)

    def take(self, rows: np.ndarray) -> Samples:
        def pick(a):
            return (None if a is None else a[rows])
        return Samples(self.xy[rows], self.score[rows], pick(self.cams), pick(self.xyz), pick(self.imu))


@dataclass
class Stats:
    """The training split's normalisation (kept in the model log's extra)."""

    x: object
    y: object
    imu: object | None = None
    skip: bool = False
    """Fusion: the standardised IMU pose is also added to the output where present (the net
    learns the correction to it)."""

    def to_dict(self) -> dict:
        d = {"norm_in": self.x.to_dict(), "norm_out": self.y.to_dict()}
        if self.imu is not None:
            d["norm_imu"] = self.imu.to_dict()
            d["imu_skip"] = self.skip
        return d

    @classmethod
    def from_dict(cls, d: dict, fusion: bool) -> Stats:
        from cbtools.pose.train_core import Normalization as N

        def get(key, size):
            n = N.from_dict(d[key])
            if n.mean.shape != (size,):
                raise ValueError(f"{key} has {n.mean.shape} values, expected {size}")
            return n

        skip = d.get("imu_skip", False) if fusion else False
        if not isinstance(skip, bool):
            raise TypeError(f"imu_skip is {skip!r}, expected true or false")
        return cls(get("norm_in", 2 * K), get("norm_out", 3 * K), get("norm_imu", 3 * K) if fusion else None,
                   skip)

    @classmethod
    def fit(cls, s: Samples, fusion: bool, skip: bool = False) -> Stats:
        from cbtools.pose.train_core import Normalization as N

        uvn = normalized_uv(s.xy, s.cams).reshape(len(s), 2 * K)
        out = N.fit(s.xyz.reshape(len(s), 3 * K))
        return cls(N.fit(uvn), out, out if fusion else None, fusion and skip)


def tensors(s: Samples, stats: Stats, rng: np.random.Generator | None = None,
            aug: Augment | None = None):
    """(x, y or None, imu or None, mask or None, skip or None) torch tensors of ``s``,
    augmented when ``rng`` is given. With ``stats.skip``, y is the target minus ``skip`` (the
    standardised IMU pose where present, else 0), and the prediction is net output + skip."""
    import torch

    xy, score = (s.xy, s.score) if rng is None else augment_2d(s.xy, s.score, rng, aug)
    x = torch.from_numpy(vision_features(normalized_uv(xy, s.cams), score, stats.x))
    y = None if s.xyz is None else torch.from_numpy(stats.y.apply(s.xyz.reshape(len(s), 3 * K)).astype(np.float32))
    imu = mask = skip = None
    if stats.imu is not None:
        pose = s.imu
        if rng is not None:
            drop = rng.uniform(size=(len(s), K)) < aug.drop_p
            drop |= (rng.uniform(size=len(s)) < aug.imu_drop_p)[:, None]
            pose = np.where(drop[..., None], np.nan, pose)
        f, m = imu_features(pose, stats.imu)
        imu, mask = torch.from_numpy(f), torch.from_numpy(m)
        if stats.skip:
            # the vision path sees which IMU keypoints are there, so it can learn to add only
            # a correction where the IMU pose is already in the output
            skip = imu[:, :3 * K].clone()
            y = None if y is None else y - skip
            x = torch.cat([x, imu[:, 3 * K:]], dim=1)
    return x, y, imu, mask, skip


@dataclass(frozen=True)
class TrainSettings:
    epochs: int
    batch: int
    width: int
    blocks: int
    dropout: float
    lr: float
    decay_rate: float
    decay_steps: int
    augment: Augment
    imu_skip: bool = False


@contextmanager
def one_thread():
    """torch on one CPU thread: the same floats whatever the core count (so a seed gives the
    same model everywhere), and on these small matrices faster than two threads contending
    (width 1024, batch 64: 117 ms/step on 1 thread, 490 ms on 2, a loaded 2-core machine)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def train(train_s: Samples, held_s: Samples, fusion: bool, cfg: TrainSettings, seed: int,
          progress=lambda it, total, **kw: it):
    """Train a LiftingNet on ``train_s``; returns (net (eval mode), arch, stats, history,
    seconds spent in the epochs).

    history: one (train loss, held-out loss or NaN, lr) per epoch; the held-out split is only
    measured, never used to choose anything. Deterministic for a seed (one thread).
    """
    with one_thread():
        return _train(train_s, held_s, fusion, cfg, seed, progress)


def _train(train_s, held_s, fusion, cfg, seed, progress):
    import torch

    from cbtools.pose import train_core as T
    from cbtools.pose.lifting.net import LiftingNet

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    stats = Stats.fit(train_s, fusion, cfg.imu_skip)
    arch = {"n_in": 4 * K if stats.skip else 3 * K, "n_out": 3 * K, "width": cfg.width, "blocks": cfg.blocks,
            "dropout": cfg.dropout, "n_imu": 4 * K if fusion else 0}
    net = LiftingNet(**arch)
    opt, sched = T.optimizer_3d(net, cfg.lr, cfg.decay_rate, cfg.decay_steps)
    held = tensors(held_s, stats) if len(held_s) else None
    n = len(train_s)
    history = []
    start = time.perf_counter()
    for _ in progress(range(cfg.epochs), cfg.epochs,
                      postfix=lambda: {"loss": history[-1][0], "held_out_loss": history[-1][1]} if history else {}):
        x, y, imu, mask, _ = tensors(train_s, stats, rng, cfg.augment)
        order = rng.permutation(n)
        losses, weights = [], []
        for i in range(0, n, cfg.batch):
            b = torch.from_numpy(order[i:i + cfg.batch])
            if len(b) < 2 and n >= 2:  # batch norm needs two samples in training mode
                continue
            losses.append(T.step_3d(net, opt, sched, x[b], y[b],
                                    None if imu is None else imu[b], None if mask is None else mask[b]))
            weights.append(len(b))
        held_loss = float("nan")
        if held is not None:
            net.eval()
            with torch.no_grad():
                held_loss = float(T.lift_loss(net(held[0], held[2], held[3]), held[1]))
        history.append((float(np.average(losses, weights=weights)), held_loss,
                        float(opt.param_groups[0]["lr"])))
    loop_s = time.perf_counter() - start
    # batch-norm statistics of the final weights over inputs drawn as in training (the
    # clean inputs alone would miss the dropped, displaced and IMU-masked inputs it learnt from)
    x, _, imu, mask, _ = tensors(train_s, stats, rng, cfg.augment)
    T.refresh_batchnorm(net, [(x[i:i + cfg.batch], None if imu is None else imu[i:i + cfg.batch],
                               None if mask is None else mask[i:i + cfg.batch])
                              for i in range(0, n, cfg.batch) if min(cfg.batch, n - i) >= 2] or [(x, imu, mask)])
    return net, arch, stats, history, loop_s


def predict(net, s: Samples, stats: Stats, batch: int = 4096) -> np.ndarray:
    """(N, K, 3) m optical-frame keypoints the net predicts for ``s`` (no NaN handling)."""
    import torch

    x, _, imu, mask, skip = tensors(s, stats)
    out = []
    net.eval()
    with torch.no_grad(), one_thread():
        for i in range(0, len(s), batch):
            sl = slice(i, i + batch)
            out.append(net(x[sl], None if imu is None else imu[sl],
                           None if mask is None else mask[sl]).numpy().astype(np.float64))
    y = np.concatenate(out) if out else np.zeros((0, 3 * K))
    if skip is not None:
        y = y + skip.numpy().astype(np.float64)
    return stats.y.invert(y).reshape(len(s), K, 3)


def mean_error_mm(pred: np.ndarray, truth: np.ndarray) -> float:
    """Mean Euclidean error, mm, over the keypoints where both are finite (NaN if none)."""
    d = np.linalg.norm(pred - truth, axis=-1)
    d = d[np.isfinite(d)]
    return float(d.mean() * 1000.0) if len(d) else float("nan")
