"""Typer commands `align`, `gc`, `reproduce`, `refine` (flags -> config -> run_stage).

Registered by cbtools/lfd/commands.py through ``register(app)``. Config defaults live in
the stage configs (cbtools/lfd/stages_algo.py); no heavy import happens here.
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from cbtools.cli_options import FORCE, OUT, QUIET


def register(app: typer.Typer) -> None:
    @app.command("align")
    def align_cmd(
        inputs: List[Path] = typer.Argument(..., help="Demonstration logs (one or more)."),
        output: Path = OUT,
        topic: str = typer.Option("/demos/*/ee_pose", help="Glob of the PoseStamped demo topics."),
        epsilon: float = typer.Option(0.002, help="RDP tolerance, m."),
        n: int = typer.Option(1500, "--n", help="Points per aligned demonstration."),
        rot_scale: float = typer.Option(0.5, help="m per unit quaternion distance in RDP/DTW."),
        window: float = typer.Option(0.25, help="DTW window, fraction of n (0: none)."),
        smooth: int = typer.Option(5, help="Moving average (samples) of the DTW index map."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """Align demonstrations: RDP -> resample to n (key points kept) -> multivariate DTW."""
        from cbtools.cli_util import invoke

        invoke("align", inputs, output, dict(topic=topic, epsilon=epsilon, n=n, rot_scale=rot_scale,
                                             window=window, smooth=smooth), force=force, quiet=quiet)

    @app.command("gc")
    def gc_cmd(
        log: Path = typer.Argument(..., help="An aligned log (cbtools align)."),
        output: Path = OUT,
        topic: str = typer.Option("/aligned/*/ee_pose", help="Glob of the aligned demo topics."),
        n_angles: int = typer.Option(64, help="Boundary samples per cross-section."),
        section_window: int = typer.Option(10, help="Half window (samples) for each demo's crossing."),
        orientation_window: int = typer.Option(7, help="Half window (samples) of the quaternion mean."),
        object_size: str = typer.Option("0.595,0.595,0.01", help="Carried object's box L,W,H, m."),
        plane_axis: str = typer.Option("0,0,1", help="Object axis normal to the installation plane."),
        tangent_length: float = typer.Option(0.05, help="m of arc each way for the directrix tangent."),
        hull: bool = typer.Option(True, help="Boundary through the convex-hull demos only."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """Generalized cylinder: directrix, frames, cross-sections, insertion point, critical orientations."""
        from cbtools.cli_util import invoke

        invoke("gc", [log], output, dict(topic=topic, n_angles=n_angles, section_window=section_window,
                                         orientation_window=orientation_window,
                                         object_size=object_size, plane_axis=plane_axis,
                                         tangent_length=tangent_length, hull=hull),
               force=force, quiet=quiet)

    @app.command("reproduce")
    def reproduce_cmd(
        log: Path = typer.Argument(..., help="A GC log (cbtools gc)."),
        output: Path = OUT,
        start: Optional[str] = typer.Option(None, help="Start X,Y,Z, m (default: random on the first cross-section)."),
        target: Optional[str] = typer.Option(None, help="New target X,Y,Z, m (Algorithm 3)."),
        method: str = typer.Option("gco", help="gc | gco1 | gco"),
        eta_outside: float = typer.Option(0.5, help="Similarity ratio for a start outside the GC."),
        coplanar_tol: float = typer.Option(0.01, help="m: a start this close to the first plane is on it."),
        converge: bool = typer.Option(True, help="End on the target (eta -> 0 after the insertion point)."),
        seed: int = typer.Option(0, help="Seed of random starts / waypoints."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """Sample a trajectory in the GC (Algorithm 1), GC or GCO, adapted to a new start/target (Algorithm 3)."""
        from cbtools.cli_util import invoke

        invoke("reproduce", [log], output,
               dict(start=start, target=target, method=method, eta_outside=eta_outside,
                    coplanar_tol=coplanar_tol, converge=converge), force=force, seed=seed, quiet=quiet)

    @app.command("refine")
    def refine_cmd(
        log: Path = typer.Argument(..., help="A trajectory log (cbtools reproduce)."),
        demo: Optional[Path] = typer.Argument(None, help="A log with the new demonstration (default: the scripted expert)."),
        output: Path = OUT,
        cell: Optional[str] = typer.Option(None, help="Target cell IX,IY of the experiment's ceiling."),
        cell_file: str = typer.Option("", help="Scene JSON: a CellSpec dict or a list of {lo, hi} boxes."),
        demo_topic: str = typer.Option("/demos/*/ee_pose", help="Topic glob of the new demonstration."),
        method: str = typer.Option("gco", help="gc | gco1 | gco"),
        epsilon: float = typer.Option(0.002, help="RDP tolerance for the new demonstration, m."),
        margin: float = typer.Option(0.0, help="Grow the boxes by this much, m."),
        seed: int = typer.Option(0, help="Seed of the scripted expert."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """Human-in-the-loop refinement (Algorithm 4): on collision add one demonstration and shift by rho."""
        from cbtools.cli_util import invoke

        inputs = [log] + ([demo] if demo is not None else [])
        invoke("refine", inputs, output, dict(cell=cell, cell_file=cell_file, demo_topic=demo_topic,
                                              method=method, epsilon=epsilon, margin=margin),
               force=force, seed=seed, quiet=quiet)
