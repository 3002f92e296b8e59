"""Typer commands `collect-demos`, `ik`, `evaluate`, `lfd-experiment` (flags -> config ->
run_stage). Defaults mirror the stage configs in cbtools/lfd/stages_sim.py; nothing heavy
is imported here."""

from __future__ import annotations

from pathlib import Path
from typing import List

import typer

from cbtools.cli_options import FORCE, OUT, QUIET

SEED = typer.Option(0, "--seed", help="Seed of every random choice (deterministic).")


def register(app: typer.Typer) -> None:
    @app.command("collect-demos")
    def collect_cmd(
        output: Path = OUT,
        targets: str = typer.Option("2,-1;2,0;2,1", help="Target cells IX,IY separated by ';'."),
        per_target: int = typer.Option(4, help="Demonstrations per target cell."),
        pos_noise_mm: float = typer.Option(3.0, help="Std of the expert's positional tremor, mm."),
        rot_noise_deg: float = typer.Option(1.5, help="Std of the expert's orientation tremor, deg."),
        samples_min: int = typer.Option(2000, help="Fewest samples of one demonstration."),
        samples_max: int = typer.Option(6000, help="Most samples of one demonstration."),
        ducts: bool = typer.Option(True, help="Place the site's ducts in the plenum."),
        start: str = typer.Option("", help="X,Y,Z tile start for every demonstration, m (default: per cell)."),
        seed: int = SEED, force: bool = FORCE, quiet: bool = QUIET,
    ):
        """Demonstrations in the simulated ceiling-tile cell by a scripted expert with human variability."""
        from cbtools.cli_util import invoke

        invoke("collect-demos", [], output,
               dict(targets=targets, per_target=per_target, pos_noise_mm=pos_noise_mm,
                    rot_noise_deg=rot_noise_deg, samples_min=samples_min, samples_max=samples_max,
                    ducts=ducts, start=start), force=force, seed=seed, quiet=quiet)

    @app.command("ik")
    def ik_cmd(
        inputs: List[Path] = typer.Argument(..., help="Trajectory logs (cbtools reproduce / refine)."),
        output: Path = OUT,
        robot: str = typer.Option("kr120", help="kr120 | kr120_e1 | kr5"),
        topic: str = typer.Option("/trajectory/ee_pose", help="Glob of the PoseStamped trajectories."),
        frame: str = typer.Option("tile", help="The poses are of the 'tile' or of 'tool0'."),
        pos_tol_mm: float = typer.Option(0.5, help="Largest position error of a reachable waypoint, mm."),
        rot_tol_deg: float = typer.Option(0.1, help="Largest orientation error of a reachable waypoint, deg."),
        velocity_scale: float = typer.Option(0.8, help="Fraction of the joints' maximum velocities used."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """Batched IK (pytorch-kinematics): poses -> JointState within joint limits; unreachable waypoints reported."""
        from cbtools.cli_util import invoke

        figures = invoke("ik", inputs, output,
                         dict(robot=robot, topic=topic, frame=frame, pos_tol_mm=pos_tol_mm,
                              rot_tol_deg=rot_tol_deg, velocity_scale=velocity_scale), force=force, quiet=quiet)
        if figures.get("unreachable"):
            typer.echo(f"warning: {figures['unreachable']} waypoint(s) unreachable; see */ik_unreachable "
                       f"in {output}", err=True)

    @app.command("evaluate")
    def evaluate_cmd(
        inputs: List[Path] = typer.Argument(..., help="Joint trajectory logs (cbtools ik)."),
        output: Path = OUT,
        method: str = typer.Option("", help="Trial label gc|gco1|gco|gct|gcot (default: from provenance)."),
        target: str = typer.Option("", help="Target cell IX,IY (default: where the trajectory ends)."),
        topic: str = typer.Option("*/joint_states", help="Glob of the JointState topics, one trial each."),
        robot: str = typer.Option("kr120", help="Robot the joints belong to."),
        ducts: bool = typer.Option(True, help="The scene has the site's ducts."),
        threshold_cm3: float = typer.Option(30.0, help="Largest non-overlap volume of a success, cm^3."),
        min_success: float = typer.Option(-1.0, help="Exit 1 below this success rate, % (< 0: no check)."),
        processes: int = typer.Option(1, help="Worker processes."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """Execute joint trajectories in pybullet; one TrialResult per trial on /trials/<method>/result."""
        from cbtools.cli_util import invoke

        figures = invoke("evaluate", inputs, output,
                         dict(method=method, target=target, topic=topic, robot=robot, ducts=ducts,
                              threshold_cm3=threshold_cm3, min_success=min_success, processes=processes),
                         force=force, quiet=quiet)
        for k, v in figures.items():
            typer.echo(f"{k}: {v}")

    @app.command("lfd-experiment")
    def experiment_cmd(
        inputs: List[Path] = typer.Argument(..., help="Demonstration logs (cbtools collect-demos)."),
        output: Path = OUT,
        starts: int = typer.Option(50, help="Phase 1: start points per GC."),
        new_starts: int = typer.Option(10, help="Phase 2: new start points."),
        new_targets: int = typer.Option(10, help="Phase 2: new target cells."),
        n: int = typer.Option(1500, "--n", help="Waypoints per aligned demonstration."),
        epsilon: float = typer.Option(0.002, help="RDP tolerance, m."),
        refine: bool = typer.Option(True, help="Phase 2: human-in-the-loop refinement on collision."),
        robot: str = typer.Option("kr120", help="Robot description."),
        threshold_cm3: float = typer.Option(30.0, help="Success threshold, cm^3."),
        processes: int = typer.Option(1, help="Worker processes for IK + execution."),
        topic: str = typer.Option("/demos/*/ee_pose", help="Glob of the demonstration topics."),
        min_success: float = typer.Option(-1.0, help="Exit 1 if GCO or GCOT is below this rate, %."),
        save_paths: int = typer.Option(2, help="Tile paths per method kept in the log for viewing."),
        seed: int = SEED, force: bool = FORCE, quiet: bool = QUIET,
    ):
        """The paper's protocol: phase 1 (GC, GCO1, GCO) and phase 2 (GCT, GCOT, refinement); prints Tables 3.4/3.5."""
        from cbtools.cli_util import invoke

        invoke("lfd-experiment", inputs, output,
               dict(starts=starts, new_starts=new_starts, new_targets=new_targets, n=n, epsilon=epsilon,
                    refine=refine, robot=robot, threshold_cm3=threshold_cm3, processes=processes,
                    topic=topic, min_success=min_success, save_paths=save_paths),
               force=force, seed=seed, quiet=quiet)
