"""Training helpers of §2.4.4, free of logs and command lines.

* ``heatmap_loss``: Eq 2.1, sum over pixels and joints of (X_p - G(X_L))^2, averaged over the
  batch and summed over the stacks (intermediate supervision).
* ``optimizer_2d`` / ``step_2d``: RMSprop, learning rate 2e-4 (§2.4.4).
* ``optimizer_3d`` / ``step_3d``: Adam, starting learning rate 2e-3 with exponential decay
  ``lr = 2e-3 * decay_rate ** (step / decay_steps)`` per batch (§2.4.4; the decay constants
  are Martinez et al.'s, 0.96 per 100,000 steps); loss Eq 2.2, the squared error summed over
  the outputs and averaged over the batch.
* ``refresh_batchnorm``: batch-norm statistics of the final weights, for inference.
* ``Normalization``: mean and std from the training split only, kept in the model log as a
  dict.

The augmentation of the 2D net's training crops is cbtools.pose.hourglass.augment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

LR_2D = 2e-4
"""RMSprop learning rate of the 2D net (§2.4.4)."""
LR_3D = 2e-3
"""Adam starting learning rate of the lifting net (§2.4.4; Martinez et al.: 1e-3)."""
DECAY_RATE_3D = 0.96
"""Exponential-decay factor of the lifting net's learning rate per DECAY_STEPS_3D steps."""
DECAY_STEPS_3D = 100_000
"""Steps (batches) over which the learning rate falls by DECAY_RATE_3D."""


def heatmap_loss(pred: torch.Tensor, target: torch.Tensor,
                 weight: torch.Tensor | None = None) -> torch.Tensor:
    """Eq 2.1 with intermediate supervision.

    pred   : (N, n_stacks, K, H, W) every stack's heatmaps.
    target : (N, K, H, W) Gaussian targets (``heatmaps.render``).
    weight : optional (N, K), 0 for a keypoint without a label (outside the crop).
    Returns the scalar sum over stacks of the batch mean of sum_{k,h,w} w_k (pred - target)^2.
    """
    if pred.ndim != 5 or pred.shape[0] != target.shape[0] or pred.shape[2:] != target.shape[1:]:
        raise ValueError(f"pred (N, S, K, H, W) and target (N, K, H, W) disagree: "
                         f"{tuple(pred.shape)} vs {tuple(target.shape)}")
    sq = (pred - target[:, None]) ** 2
    if weight is not None:
        sq = sq * weight[:, None, :, None, None]
    return sq.sum(dim=(2, 3, 4)).mean(dim=0).sum()


def optimizer_2d(net: nn.Module, lr: float = LR_2D) -> torch.optim.Optimizer:
    """RMSprop for the stacked hourglass (§2.4.4)."""
    return torch.optim.RMSprop(net.parameters(), lr=lr)


def step_2d(net: nn.Module, opt: torch.optim.Optimizer, images: torch.Tensor,
            target: torch.Tensor, weight: torch.Tensor | None = None) -> float:
    """One training step: images (N, 3, S, S) normalised, target (N, K, Hm, Hm). Returns the loss."""
    net.train()
    opt.zero_grad(set_to_none=True)
    loss = heatmap_loss(net(images), target, weight)
    loss.backward()
    opt.step()
    return float(loss.detach())


@torch.no_grad()
def refresh_batchnorm(net: nn.Module, batches) -> None:
    """Recompute every batch-norm layer's running mean and variance as the plain average over
    ``batches`` (an iterable of network inputs, e.g. the training images), with the weights as
    they are now. The running averages kept during training (momentum 0.1) lag behind weights
    that still move fast; this makes eval mode (inference) see the statistics of the final net.
    Leaves the net in eval mode.
    """
    bns = [m for m in net.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    saved = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
    net.train()
    for b in batches:
        net(*b) if isinstance(b, tuple) else net(b)
    for m, mom in zip(bns, saved):
        m.momentum = mom
    net.eval()


def optimizer_3d(net: nn.Module, lr: float = LR_3D, decay_rate: float = DECAY_RATE_3D,
                 decay_steps: int = DECAY_STEPS_3D):
    """Adam with per-step exponential decay lr * decay_rate ** (step / decay_steps).

    Returns (optimizer, scheduler); call ``scheduler.step()`` after every ``optimizer.step()``
    (``step_3d`` does).
    """
    if not (lr > 0 and 0 < decay_rate <= 1 and decay_steps > 0):
        raise ValueError(f"need lr > 0, 0 < decay_rate <= 1, decay_steps > 0; "
                         f"got {lr}, {decay_rate}, {decay_steps}")
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=decay_rate ** (1.0 / decay_steps))
    return opt, sched


def lift_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Eq 2.2: sum over outputs of (f(X_2D, X_sensor) - X_3D)^2, averaged over the batch."""
    return ((pred - target) ** 2).sum(dim=1).mean()


def step_3d(net: nn.Module, opt: torch.optim.Optimizer, sched, x: torch.Tensor, y: torch.Tensor,
            imu: torch.Tensor | None = None, imu_mask: torch.Tensor | None = None) -> float:
    """One training step of the lifting (or fusion) net on x (N, n_in) -> y (N, n_out)."""
    net.train()
    opt.zero_grad(set_to_none=True)
    loss = lift_loss(net(x, imu, imu_mask), y)
    loss.backward()
    opt.step()
    if sched is not None:
        sched.step()
    return float(loss.detach())


@dataclass(frozen=True)
class Normalization:
    """x_n = (x - mean) / std, per feature; statistics of the training split only."""

    mean: np.ndarray
    """(D,) or (C,) mean of each feature (channel)."""
    std: np.ndarray
    """Same shape, standard deviation (at least ``eps``)."""

    @classmethod
    def fit(cls, x: np.ndarray, axis: int | tuple[int, ...] = 0, eps: float = 1e-6) -> Normalization:
        """Statistics of training samples x over ``axis`` (e.g. 0 for (N, D) vectors, (0, 1, 2)
        for (N, H, W, C) images); NaN entries are left out."""
        a = np.asarray(x, dtype=np.float64)
        if not np.isfinite(a).any():
            raise ValueError("no finite training value to take statistics from")
        mean = np.nanmean(a, axis=axis)
        std = np.maximum(np.nanstd(a, axis=axis), eps)
        return cls(mean=np.nan_to_num(mean), std=np.where(np.isfinite(std), std, 1.0))

    def apply(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, dtype=np.float64) - self.mean) / self.std

    def invert(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=np.float64) * self.std + self.mean

    def to_dict(self) -> dict:
        """Plain lists, for the model log's JSON."""
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Normalization:
        mean, std = np.asarray(d["mean"], dtype=np.float64), np.asarray(d["std"], dtype=np.float64)
        if mean.shape != std.shape or not (np.isfinite(mean).all() and np.isfinite(std).all()
                                           and (std > 0).all()):
            raise ValueError("normalization needs finite mean and std of one shape, std > 0")
        return cls(mean=mean, std=std)
