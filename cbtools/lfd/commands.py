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
        why = []
        if figures.get("out_of_reach"):
            why.append(f"{figures['out_of_reach']} out of reach (more than {figures['reach_m']:g} m "
                       f"from the robot's base)")
        if figures.get("not_converged"):
            why.append(f"{figures['not_converged']} not converged (within reach, no joint solution "
                       f"within --pos-tol-mm / --rot-tol-deg)")
        at = f" ({figures['unreachable_at']})" if figures.get("unreachable_at") else ""
        typer.echo(f"warning: {figures['unreachable']} of {figures['waypoints']} waypoint(s) "
                   f"unreachable{at}" + (f": {', '.join(why)}" if why else "")
                   + f"; see */ik_unreachable in {kwargs['output']}", err=True)


def _align_summary(figures: dict, kwargs: dict) -> None:
    if kwargs.get("quiet"):
        return
    capped = figures.get("key_points_capped") or 0
    typer.echo(f"align: {figures['demos']} demonstrations, {figures['n']} points each, "
               f"{figures['key_points']} key points (RDP within {figures['tolerance_mm']:g} mm"
               + (f", {figures['key_points_dropped']} dropped in {capped} capped demo(s)" if capped else "")
               + f"), reference {figures['reference']}; aligned demos within "
               f"{figures['spread_mm']:g} mm of their mean -> {kwargs['output']}", err=True)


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
                  inputs=Args.many("inputs", "Demonstration logs (one or more)."),
                  after=_align_summary)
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
