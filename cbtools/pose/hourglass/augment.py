"""Training-crop augmentation of the 2D net (§2.5.1), free of logs and command lines.

``augment``: scale, rotation and colour jitter of a training crop, applied to image and
keypoints together, from a seeded generator; ``Augmentation`` holds the ranges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.pose.hourglass import crops


@dataclass(frozen=True)
class Augmentation:
    """Ranges of the random training transforms (§2.5.1)."""

    scale: tuple[float, float] = (0.75, 1.25)
    """Content magnification, drawn uniformly."""
    rotation_deg: float = 30.0
    """Largest rotation either way, degrees, drawn uniformly."""
    rotation_p: float = 0.4
    """Share of samples rotated (Newell et al. rotate 40%)."""
    colour: float = 0.2
    """Per-channel gain drawn from [1 - colour, 1 + colour]."""
    brightness: float = 0.1
    """Offset drawn from [-brightness, brightness] times the value range."""

    def __post_init__(self):
        lo, hi = self.scale
        if not (0 < lo <= hi) or not 0 <= self.rotation_deg <= 180 or not 0 <= self.rotation_p <= 1 \
                or not 0 <= self.colour < 1 or not 0 <= self.brightness < 1:
            raise ValueError(f"augmentation ranges out of bounds: {self}")


def augment(image: np.ndarray, keypoints: np.ndarray, box: crops.Box, size: int,
            rng: np.random.Generator, aug: Augmentation = Augmentation(),
            value_range: float = 255.0, fill: float | np.ndarray = 0.0):
    """A randomly scaled, rotated and colour-jittered crop of one training image.

    image     : (H, W, 3) original image, values in [0, value_range].
    keypoints : (K, 2) original px (NaN for none).
    Returns (crop (size, size, 3) float32 in [0, value_range], keypoints (K, 2) crop px,
    crop_T_image (3, 3)). The same transform moves the pixels and the keypoints.
    """
    scale = rng.uniform(*aug.scale)
    rot = rng.uniform(-aug.rotation_deg, aug.rotation_deg) if rng.uniform() < aug.rotation_p else 0.0
    gain = rng.uniform(1.0 - aug.colour, 1.0 + aug.colour, size=3)
    offset = rng.uniform(-aug.brightness, aug.brightness) * value_range
    m = crops.crop_transform(box, size, rotation_deg=rot, scale=scale)
    crop = crops.warp_image(image, m, size, fill=fill)
    crop = np.clip(crop * gain.astype(np.float32) + np.float32(offset), 0.0, value_range)
    return crop.astype(np.float32), crops.image_to_crop(keypoints, m), m
