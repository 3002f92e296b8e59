"""The LfD commands, each derived from its stage's config (cbtools/lfd/<method>/config.py)."""

from __future__ import annotations

import typer

from cbtools.cli_stage import Arg, Args, stage_command
from cbtools.lfd.align.config import AlignConfig
from cbtools.lfd.demos.config import CollectConfig
from cbtools.lfd.execution.config import EvaluateStageConfig, IKStageConfig
from cbtools.lfd.experiment.config import ExperimentStageConfig
from cbtools.lfd.gc.config import GCConfig
from cbtools.lfd.reproduce.config import RefineConfig, ReproduceConfig


def _warn_unreachable(figures: dict, kwargs: dict) -> None:
    if figures.get("unreachable"):
        typer.echo(f"warning: {figures['unreachable']} waypoint(s) unreachable; see "
                   f"*/ik_unreachable in {kwargs['output']}", err=True)


def _print_figures(figures: dict, kwargs: dict) -> None:
    for k, v in figures.items():
        typer.echo(f"{k}: {v}")


def register(app: typer.Typer) -> None:
    # simulation side
    stage_command(app, "collect-demos", CollectConfig,
                  "Demonstrations in the simulated ceiling-tile cell by a scripted expert with "
                  "human variability.", seed=True)
    stage_command(app, "ik", IKStageConfig,
                  "Batched IK (pytorch-kinematics): poses -> JointState within joint limits; "
                  "unreachable waypoints reported.",
                  inputs=Args.many("inputs", "Trajectory logs (cbtools reproduce / refine)."),
                  after=_warn_unreachable)
    stage_command(app, "evaluate", EvaluateStageConfig,
                  "Execute joint trajectories in pybullet; one TrialResult per trial on "
                  "/trials/<method>/result.",
                  inputs=Args.many("inputs", "Joint trajectory logs (cbtools ik)."),
                  after=_print_figures)
    stage_command(app, "lfd-experiment", ExperimentStageConfig,
                  "The paper's protocol: phase 1 (GC, GCO1, GCO) and phase 2 (GCT, GCOT, "
                  "refinement); prints Tables 3.4/3.5.",
                  inputs=Args.many("inputs", "Demonstration logs (cbtools collect-demos)."),
                  seed=True)
    # algorithm side
    stage_command(app, "align", AlignConfig,
                  "Align demonstrations: RDP -> resample to n (key points kept) -> "
                  "multivariate DTW.",
                  inputs=Args.many("inputs", "Demonstration logs (one or more)."))
    stage_command(app, "gc", GCConfig,
                  "Generalized cylinder: directrix, frames, cross-sections, insertion point, "
                  "critical orientations.",
                  inputs=Args.one("log", "An aligned log (cbtools align)."))
    stage_command(app, "reproduce", ReproduceConfig,
                  "Sample a trajectory in the GC (Algorithm 1), GC or GCO, adapted to a new "
                  "start/target (Algorithm 3).",
                  inputs=Args.one("log", "A GC log (cbtools gc)."), seed=True)
    stage_command(app, "refine", RefineConfig,
                  "Human-in-the-loop refinement (Algorithm 4): on collision add one "
                  "demonstration and shift by rho.",
                  inputs=(Arg("log", "A trajectory log (cbtools reproduce)."),
                          Arg("demo", "A log with the new demonstration (default: the "
                                      "scripted expert).", optional=True)),
                  seed=True)
