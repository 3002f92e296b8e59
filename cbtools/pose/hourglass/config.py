"""Configs of train-2d / infer-2d (issue 12, §2.4.1); light: no torch at import.

Field name = CLI flag = pipeline key; the string under a field is its help. The network sizes
come from ``--preset`` (cbtools.pose.hourglass.net.PRESETS); ``--stacks`` and ``--width``
override the preset's for tests and small fixtures, within cbtools.model_log.ARCH_LIMITS.
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.params import param

PRESET_NAMES = ("cpu", "paper")
"""The names of cbtools.pose.hourglass.net.PRESETS (checked against them in the tests)."""
CROP_MODES = ("auto", "two-pass")
MAX_EPOCHS = 10_000
MAX_BATCH = 1024
MAX_THREADS = 256


@dataclass(frozen=True)
class Train2DConfig:
    preset: str = param("cpu", choices=PRESET_NAMES,
                        help="Network and input sizes: cpu (128-px crops, 32-px heatmaps, 4 stacks, "
                             "width 64; trains on 2 cores) or paper (§2.4.1: 256 px, 64-px "
                             "heatmaps, 4 stacks, width 256/384; for a GPU).")
    epochs: int = param(10, min=1, max=MAX_EPOCHS,
                        help="Passes over the training split (cpu preset on 2 cores: about 2.5 "
                             "min per 2,000 images).")
    batch: int = param(16, min=1, max=MAX_BATCH, help="Training images per RMSprop step.")
    lr: float = param(2e-4, min=0.0, max=1.0, min_exclusive=True,
                      help="RMSprop learning rate (§2.4.4: 2e-4).")
    pad: float = param(1.25, min=1.0, max=4.0,
                       help="Crop side / the longer side of the annotated machine box.")
    whole_image: float = param(0.25, min=0.0, max=1.0,
                               help="Share of training samples cropped to the whole image, so the "
                                    "first pass of infer-2d on unannotated images works.")
    eval_frames: int = param(200, min=0, max=100_000,
                             help="Frames of each split scored after every epoch for the learning "
                                  "curve (/train/pck, /train/val_loss, /train/val_pck); evaluation "
                                  "only, never used to choose anything.")
    threads: int = param(1, min=1, max=MAX_THREADS,
                         help="CPU threads of torch; weights are bit-identical for the same "
                              "inputs, parameters, seed and thread count. On 2 shared cores, 2 "
                              "threads ran 2-5x slower than 1 whenever another job held a core.")
    stacks: int = param(0, min=0, max=16, help="Hourglass modules; 0 = the preset's (tests, fixtures).")
    width: int = param(0, min=0, max=1024, help="Channels between hourglasses; 0 = the preset's.")


@dataclass(frozen=True)
class Infer2DConfig:
    batch: int = param(16, min=1, max=MAX_BATCH, help="Images per network batch.")
    crop: str = param("auto", choices=CROP_MODES,
                      help="auto: crop the annotated machine box where the image log has "
                           "/pose/keypoints2d at the image's time (the MPII protocol), else two "
                           "passes (whole image, then a crop around its keypoints); two-pass: "
                           "always two passes, annotation or not.")
    threads: int = param(1, min=1, max=MAX_THREADS, help="CPU threads of torch (see train-2d --threads).")
