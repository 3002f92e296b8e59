"""Configs and commands of the CTRL stages (issue 13, §3.4, §3.6.2); light: no torch at import.

Field name = CLI flag = pipeline key; the string under a field is its help. Checks that need
more than a range (view names, the phase) raise ValueError in ``__post_init__`` (exit 2, one
sentence).
"""

from __future__ import annotations

from dataclasses import dataclass

import typer

from cbtools.cli_stage import Arg, Args, stage_command
from cbtools.ctrl import names as N
from cbtools.params import param

CELLS = ("realistic", "simple")
MODES = ("conditioned", "per-scene")
REWARDS = ("translated", "oracle")
MAX_SIZE = 256
MAX_SCENES = 5000
MAX_ITERATIONS = 1_000_000
MAX_TIMESTEPS = 100_000_000


def parse_views(text: str, flag: str = "--views") -> tuple[str, ...]:
    """'iso,bottom' -> ('iso', 'bottom'); ValueError naming an unknown or repeated view."""
    if not isinstance(text, str):
        raise ValueError(f"{flag} must be a comma-separated list of views, got {text!r}")
    views = tuple(v.strip() for v in text.split(",") if v.strip())
    if not views:
        raise ValueError(f"{flag} is empty; expected some of {', '.join(N.VIEWS)}")
    for v in views:
        if v not in N.VIEWS:
            raise ValueError(f"{flag}: unknown view {v!r}; expected some of {', '.join(N.VIEWS)}")
    if len(set(views)) != len(views):
        raise ValueError(f"{flag}: a view is named twice in {text!r}")
    return views


@dataclass(frozen=True)
class RenderDemosConfig:
    views: str = param("iso,bottom", help="Camera viewpoints to render (Fig 3.22): iso, bottom.")
    size: int = param(48, min=16, max=MAX_SIZE, help="Side of the square frames, px (§3.4.3: 48).")
    frames: int = param(25, min=2, max=500,
                        help="Frames per video, evenly timed from the first to the last sample "
                             "of the demonstration (the reference code: 25, every second of 50).")
    scenes: int = param(0, min=0, max=MAX_SCENES,
                        help="Also render this many demonstrations of the scripted expert in "
                             "random scenes (random start, random target cell outside the "
                             "phase-2 cells); the seed used 1,500 simulated videos.")
    cell: str = param("realistic", choices=CELLS,
                      help="Cell model the videos show and the expert demonstrates in.")
    topic: str = param("/demos/*/ee_pose", help="Glob of the demonstration topics in the input log.")

    def __post_init__(self):
        parse_views(self.views)


@dataclass(frozen=True)
class MakeScenesConfig:
    phase: int = param(1, min=0, max=2,
                       help="1: starts near the demonstrated ones, the three demonstrated cells; "
                            "2: new starts and the ten never-demonstrated cells (the GCOT protocol); "
                            "0: training scenes for the learner (random starts and cells, never a "
                            "phase-2 cell, as render-demos --scenes).")
    n: int = param(15, min=1, max=MAX_SCENES, help="Scenes to make (cycling over the phase's cells).")
    views: str = param("iso,bottom", help="Camera viewpoints of the first frames: iso, bottom.")
    size: int = param(48, min=16, max=MAX_SIZE, help="Side of the square frames, px.")
    cell: str = param("realistic", choices=CELLS, help="Cell model of the scenes.")

    def __post_init__(self):
        parse_views(self.views)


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


def register(app: typer.Typer) -> None:
    """Add the CTRL commands to the cbtools app."""
    stage_command(app, "render-demos", RenderDemosConfig,
                  "Demonstration videos (Fig 3.22) in the pybullet ceiling-tile cell: the given "
                  "demonstrations and --scenes more by the scripted expert.",
                  inputs=(Arg("demos", "Log with demonstrations (/demos/*/ee_pose, collect-demos).",
                              optional=True),), seed=True)
    stage_command(app, "make-scenes", MakeScenesConfig,
                  "Target scenes for the learner: the first frame from each view and a CtrlScene.",
                  seed=True)
    stage_command(app, "train-ctrl", TrainCtrlConfig,
                  "The context translation model (§3.4.2-3.4.3): L_trans + L_rec + L_align; "
                  "writes a model log.",
                  inputs=Args.many("videos", "render-demos logs."), seed=True)
    stage_command(app, "translate", TranslateConfig,
                  "The demonstrations translated into each target scene; Table 3.3 on "
                  "/translation/result.",
                  inputs=(Arg("model", "Model log from train-ctrl."),
                          Arg("videos", "render-demos log: the demonstrations to translate."),
                          Arg("scenes", "make-scenes log: the target scenes.")))
    stage_command(app, "train-policy", TrainPolicyConfig,
                  "TRPO (sb3-contrib) on the translated reward (Eq 3.8-3.10); writes a policy log.",
                  inputs=(Arg("model", "Model log from train-ctrl."),
                          Arg("videos", "render-demos log: the demonstrations."),
                          Arg("scenes", "make-scenes log: the scenes to learn in.")), seed=True)
    stage_command(app, "run-ctrl", RunCtrlConfig,
                  "Execute a policy in each scene and score it like the other methods "
                  "(/trials/ctrl/result, /trials/ctrl_new/result).",
                  inputs=(Arg("policy", "Policy log from train-policy."),
                          Arg("scenes", "make-scenes log: the scenes to execute in.")))
