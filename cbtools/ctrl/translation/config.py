"""The configs of train-ctrl and translate (§3.4.2-3.4.3, §3.6.1-3.6.2): one frozen dataclass
per stage, light (no torch at import).

Field name = CLI flag = pipeline key; the string under a field is its help. Checks that need
more than a range raise ValueError in ``__post_init__`` (exit 2, one sentence).
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.params import param

MAX_ITERATIONS = 1_000_000


@dataclass(frozen=True)
class TrainCtrlConfig:
    iterations: int = param(3000, min=1, max=MAX_ITERATIONS,
                            help="Adam steps (§3.6.1: 10,000 at batch 50 on a GPU).")
    batch: int = param(32, min=1, max=1024,
                       help="(source frame, context, target frame) triples per step.")
    lr: float = param(1e-4, min=0.0, max=1.0, min_exclusive=True,
                      help="Adam learning rate (the reference code's 1e-4; the seed fine-tuned a "
                           "pretrained model at 1e-5).")
    dropout: float = param(0.5, min=0.0, max=0.95, help="Dropout before the linear layers (Table 3.1: 0.5).")
    batch_norm: bool = param(False, help="Batch normalisation after the convolutions (§3.4.3 says "
                                         "BN; the reference code has none: docs/ctrl.md).")
    eval_every: int = param(100, min=1, max=MAX_ITERATIONS,
                            help="Iterations between the held-out losses on /train/val_* "
                                 "(videos of scenes never trained on; evaluation only).")
    held_out: float = param(0.1, min=0.0, max=0.5,
                            help="Share of the videos (whole videos, by scene) kept out of training "
                                 "for the learning curve.")
    threads: int = param(1, min=1, max=256, help="CPU threads of torch.")


@dataclass(frozen=True)
class TranslateConfig:
    singly: int = param(2, min=0, max=100,
                        help="Demonstrations also translated one by one (besides their mean).")
    threshold_cm2: float = param(30.0, min=0.0, min_exclusive=True,
                                 help="Largest non-overlap area of a successful translation, cm^2 "
                                      "(§3.6.2: 0.5 cm x 60 cm = 30).")
