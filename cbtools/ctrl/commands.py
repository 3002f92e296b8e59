"""The CTRL commands, each derived from its stage's config (cbtools/ctrl/<method>/config.py)."""

from __future__ import annotations

import typer

from cbtools.cli_stage import Arg, Args, stage_command
from cbtools.ctrl.policy.config import RunCtrlConfig, TrainPolicyConfig
from cbtools.ctrl.translation.config import TrainCtrlConfig, TranslateConfig
from cbtools.ctrl.videos.config import MakeScenesConfig, RenderDemosConfig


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
