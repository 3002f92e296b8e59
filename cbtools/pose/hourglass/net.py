"""The network of §2.4.1: the stacked hourglass (2D, Fig 2.3/2.4).

StackedHourglass, as §2.4.1 lists it:

* stem: Conv1 7x7 stride 2 (+BN+ReLU) and a residual block, a 2x2 max-pool (input/4: 64 px
  for a 256-px input), then three residual blocks up to ``width`` channels (256 in the seed);
* ``n_stacks`` hourglass modules (four in the seed) of depth 4 (Fig 2.4): an upper route of
  one residual block at the input resolution; a lower route of max-pool, residual block to
  ``width + increase`` channels (384 in the seed), the next-smaller hourglass (or a residual
  block at the bottom), a residual block back to ``width`` and a nearest-neighbour upsampling;
  the two routes are summed;
* per stack, the output-prediction module: a residual block and a 1x1 convolution + BN +
  ReLU (the features), then the final 1x1 convolution, without batch normalisation or ReLU,
  giving one heatmap per joint (weights drawn with std 1e-3, so heatmaps start near zero);
* between stacks, the residual link: ``x_next = x + conv1x1(features) + conv1x1(heatmaps)``,
  the two 1x1 convolutions without batch normalisation.

The seed exempts "the convolutional layers in the output prediction module" from batch
normalisation. Here, as in the reference, only the heatmap and residual-link convolutions are
exempt: without BN on the feature convolution the features' scale is unbounded, and on the
8-image overfitting test the loss after 60 steps was 36x higher (docs/pose_estimation.md).

``forward`` returns every stack's heatmaps (intermediate supervision: the loss is applied to
each). Residual blocks are pre-activation bottlenecks (BN-ReLU-conv1x1, BN-ReLU-conv3x3,
BN-ReLU-conv1x1 at half the channels, 1x1 skip where the channel count changes), as in the
reference implementation (princeton-vl/pytorch_stacked_hourglass).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class HourglassPreset:
    """Input and network sizes of one 2D-net configuration."""

    input_px: int
    """Side of the square network crop, px."""
    heatmap_px: int
    """Side of the output heatmaps, px (input_px / 4)."""
    n_stacks: int
    """Number of hourglass modules."""
    width: int
    """Channels between the hourglass modules."""
    increase: int
    """Extra channels of each hourglass's lower route at its top level (seed: 256 -> 384)."""
    sigma: float
    """Standard deviation of the Gaussian target, heatmap px (Eq 2.1: 1 px)."""

    def to_dict(self) -> dict:
        return asdict(self)


PRESETS: dict[str, HourglassPreset] = {
    # trains on two CPU cores: 128-px crops, 32-px heatmaps
    "cpu": HourglassPreset(input_px=128, heatmap_px=32, n_stacks=4, width=64, increase=0, sigma=1.0),
    # §2.4.1: 256-px input, 64-px heatmaps, four hourglass modules, 256 channels, 384 below
    "paper": HourglassPreset(input_px=256, heatmap_px=64, n_stacks=4, width=256, increase=128, sigma=1.0),
}
"""The 2D-net presets by name (``--preset``)."""


class Residual(nn.Module):
    """Pre-activation bottleneck residual block, c_in -> c_out channels, same resolution."""

    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        mid = max(c_out // 2, 1)
        self.body = nn.Sequential(
            nn.BatchNorm2d(c_in), nn.ReLU(inplace=True), nn.Conv2d(c_in, mid, 1),
            nn.BatchNorm2d(mid), nn.ReLU(inplace=True), nn.Conv2d(mid, mid, 3, padding=1),
            nn.BatchNorm2d(mid), nn.ReLU(inplace=True), nn.Conv2d(mid, c_out, 1))
        self.skip = nn.Identity() if c_in == c_out else nn.Conv2d(c_in, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.skip(x) + self.body(x)


class Hourglass(nn.Module):
    """Fig 2.4, recursively ``depth`` times: upper route + (pool, lower routes, upsample)."""

    def __init__(self, depth: int, channels: int, increase: int = 0):
        super().__init__()
        low = channels + increase
        self.up = Residual(channels, channels)
        self.pool = nn.MaxPool2d(2, 2)
        self.low1 = Residual(channels, low)
        # only the top level widens (the reference's recursion passes no increase)
        self.low2 = Hourglass(depth - 1, low) if depth > 1 else Residual(low, low)
        self.low3 = Residual(low, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        low = self.low3(self.low2(self.low1(self.pool(x))))
        # explicit size: an odd side pools down and comes back to the same side
        return self.up(x) + nn.functional.interpolate(low, size=x.shape[-2:], mode="nearest")


def _conv_bn_relu(c_in: int, c_out: int, k: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, k, stride, padding=k // 2),
                         nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class StackedHourglass(nn.Module):
    """§2.4.1's 2D network. Input (N, 3, S, S) normalised image; output (N, n_stacks, n_joints,
    S/4, S/4) heatmaps of every stack (the last is the prediction)."""

    def __init__(self, n_stacks: int = 4, width: int = 256, n_joints: int = 4, increase: int = 0,
                 depth: int = 4, in_channels: int = 3):
        super().__init__()
        if n_stacks < 1 or width < 2 or n_joints < 1 or depth < 1 or increase < 0:
            raise ValueError(f"need n_stacks >= 1, width >= 2, n_joints >= 1, depth >= 1, "
                             f"increase >= 0; got {n_stacks}, {width}, {n_joints}, {depth}, {increase}")
        self.n_stacks, self.n_joints, self.depth = n_stacks, n_joints, depth
        c1 = min(64, width)
        c2 = min(128, width)
        # two convolutions and a max-pool, then three convolutions (residual blocks)
        self.stem = nn.Sequential(
            _conv_bn_relu(in_channels, c1, 7, stride=2), Residual(c1, c2), nn.MaxPool2d(2, 2),
            Residual(c2, c2), Residual(c2, c2), Residual(c2, width))
        self.hourglasses = nn.ModuleList(Hourglass(depth, width, increase) for _ in range(n_stacks))
        self.features = nn.ModuleList(
            nn.Sequential(Residual(width, width), _conv_bn_relu(width, width, 1))
            for _ in range(n_stacks))
        self.heads = nn.ModuleList(nn.Conv2d(width, n_joints, 1) for _ in range(n_stacks))
        self.merge_features = nn.ModuleList(nn.Conv2d(width, width, 1) for _ in range(n_stacks - 1))
        self.merge_preds = nn.ModuleList(nn.Conv2d(n_joints, width, 1) for _ in range(n_stacks - 1))
        for head in self.heads:
            # heatmaps start near zero (as HRNet's final layer), not at the scale of the features
            nn.init.normal_(head.weight, std=1e-3)
            nn.init.zeros_(head.bias)

    @classmethod
    def from_preset(cls, preset: HourglassPreset, n_joints: int = 4) -> StackedHourglass:
        return cls(n_stacks=preset.n_stacks, width=preset.width, n_joints=n_joints,
                   increase=preset.increase)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.stem(x)
        out = []
        for i in range(self.n_stacks):
            feat = self.features[i](self.hourglasses[i](x))
            pred = self.heads[i](feat)
            out.append(pred)
            if i < self.n_stacks - 1:
                # residual link: prior input + features + the prediction fed back
                x = x + self.merge_features[i](feat) + self.merge_preds[i](pred)
        return torch.stack(out, dim=1)
