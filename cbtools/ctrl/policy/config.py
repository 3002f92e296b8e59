"""The configs of train-policy and run-ctrl (§3.4.4-3.4.5, §3.6.2-3.6.3): one frozen dataclass
per stage, light (no torch at import).

Field name = CLI flag = pipeline key; the string under a field is its help. Checks that need
more than a range raise ValueError in ``__post_init__`` (exit 2, one sentence).
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.ctrl.checks import MAX_SCENES, parse_views
from cbtools.params import param

MODES = ("conditioned", "per-scene")
REWARDS = ("translated", "oracle")
MAX_TIMESTEPS = 100_000_000


@dataclass(frozen=True)
class TrainPolicyConfig:
    mode: str = param("conditioned", choices=MODES,
                      help="conditioned: one policy over every scene given, its observation holding "
                           "the scene's context encoding; per-scene: one TRPO run per scene (the "
                           "seed's protocol).")
    reward: str = param("translated", choices=REWARDS,
                        help="translated: Eq 3.10 against the demonstrations translated into the "
                             "scene; oracle: minus the tile's distance to its resting pose in the "
                             "target cell (debugging the RL loop).")
    timesteps: int = param(100_000, min=1, max=MAX_TIMESTEPS,
                           help="Environment steps of TRPO (per scene with --mode per-scene).")
    alpha: float = param(1.0, min=0.0, max=1000.0, help="Weight of the image term (Eq 3.10; 1 for push/reach).")
    view: str = param("iso", help="The camera the reward sees (§3.6.2: iso only for the task).")
    max_scenes: int = param(0, min=0, max=MAX_SCENES,
                            help="Use only the first N scenes (0: all); the per-scene mode trains one "
                                 "policy each.")
    n_steps: int = param(1024, min=16, max=1_000_000, help="Environment steps per TRPO update.")
    threads: int = param(1, min=1, max=256, help="CPU threads of torch.")

    def __post_init__(self):
        parse_views(self.view, "--view")


@dataclass(frozen=True)
class RunCtrlConfig:
    threshold_cm3: float = param(30.0, min=0.0, min_exclusive=True,
                                 help="Largest non-overlap volume of a successful installation, cm^3 (§3.6.3).")
    processes: int = param(1, min=1, max=64, help="Worker processes for IK + execution.")
    frames: bool = param(True, help="Also write what the policy's camera saw (/executed/...).")
