"""Configs of train-3d and infer-3d (issue 12, §2.4.2); light: no torch at import.

``TrainLift`` holds the training fields train-3d shares with train-fusion (whose config,
cbtools.pose.fusion.config, derives from it).
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.params import param

SOURCES_2D = ("auto", "truth", "estimate")


@dataclass(frozen=True)
class TrainLift:
    epochs: int = param(100, min=1, max=100_000)
    """Passes over the training split (the learning rate decays per step, see --decay-steps)."""
    batch: int = param(64, min=2, max=65_536)
    """Training frames per step."""
    width: int = param(1024, min=8, max=8192)
    """Units of each linear layer (§2.4.2 / Martinez et al.: 1024)."""
    blocks: int = param(2, min=1, max=8)
    """Residual blocks ("repeated twice", §2.4.2)."""
    dropout: float = param(0.5, min=0.0, max=0.99)
    """Dropout after every linear layer (§2.4.2: 0.5)."""
    lr: float = param(2e-3, min=0.0, min_exclusive=True, max=1.0)
    """Adam's starting learning rate (§2.4.4: 2e-3)."""
    decay_rate: float = param(0.96, min=0.0, min_exclusive=True, max=1.0)
    """Exponential decay: the learning rate is multiplied by this every --decay-steps steps."""
    decay_steps: int = param(100, min=1, max=10_000_000)
    """Steps per --decay-rate factor. Martinez et al.'s 0.96 per 100,000 steps ends their
    ~4.8M-step run at 0.14x; a 2,000-frame split at batch 64 takes 32 steps per epoch, so 100
    steps ends 100 epochs (3,200 steps) at 0.27x."""
    source_2d: str = param("auto", choices=SOURCES_2D)
    """2D input: auto (a dataset's /pose2d/keypoints where it has one, else the annotation
    /pose/keypoints2d), truth (the annotation, Martinez-style) or estimate (/pose2d/keypoints)."""
    noise_px: float = param(2.0, min=0.0, max=1000.0)
    """Gaussian noise added to the training 2D keypoints, px of the original image (std; 2 px
    suits the 256-px lab images, scale it with the image size)."""
    drop_p: float = param(0.05, min=0.0, max=1.0)
    """Chance a training keypoint is dropped (missing, score 0)."""
    corrupt_p: float = param(0.05, min=0.0, max=1.0)
    """Chance a training keypoint is displaced far with a low score (< 0.3)."""


@dataclass(frozen=True)
class Train3DConfig(TrainLift):
    """train-3d: the lifting network of §2.4.2."""

    drop_p: float = param(0.0, min=0.0, max=1.0)
    """Chance a training keypoint is dropped (missing, score 0); 0 as Martinez et al. (on a
    400-frame lab set 0.02 with --corrupt-p 0.02 raised the held-out error by a third)."""
    corrupt_p: float = param(0.0, min=0.0, max=1.0)
    """Chance a training keypoint is displaced far with a low score (< 0.3)."""


@dataclass(frozen=True)
class Infer3DConfig:
    min_keypoints: int = param(2, min=1, max=4)
    """Fewest 2D keypoints a frame needs; below it the whole 3D estimate is missing. A
    missing 2D keypoint enters the net as the training mean with score 0, and its 3D
    keypoint is written missing (NaN, score 0)."""
