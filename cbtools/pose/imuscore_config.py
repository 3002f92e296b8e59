"""Configs and commands of imu-pose and score-pose (issue 12); light: no numpy/torch at import."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import typer

from cbtools.errors import BadInput
from cbtools.params import param

SPLITS = ("auto", "test", "train", "all")
MACHINES = ("", "excavator", "kuka-bucket")
"""--machine values: '' = the log's own, else cbtools.sim.excavator.MACHINES."""


@dataclass(frozen=True)
class ImuPoseConfig:
    machine: str = param("", help="Rig whose URDF gives the link lengths; '' = the log's "
                              "(/camera/segmentation/labels machine).")
    max_gap: float = param(1.5, min=1.0, max=100.0,
                           help="Widest spacing of two IMU samples interpolated between (slerp), "
                                "in IMU periods (the median sample spacing); a wider gap is "
                                "missing data: an image in it takes a sample only within half a "
                                "period, else its IMU keypoints are NaN (score 0).")

    def __post_init__(self) -> None:
        if self.machine not in MACHINES:
            raise BadInput(f"--machine '{self.machine}' is unknown; known machines: "
                           f"{', '.join(m for m in MACHINES if m)} (or '' for the log's own)")


@dataclass(frozen=True)
class ScorePoseConfig:
    split: str = param("auto", choices=SPLITS,
                       help="Frames Tables 2.3-2.6 score: test (is_validation true), train, all, "
                            "or auto = test where the truth has test frames, else all. The "
                            "occlusion protocol (Fig 2.21/2.22/2.25) always scores all its points.")
    alpha: float = param(0.5, min=0.0, max=10.0, min_exclusive=True,
                         help="PCKb threshold: this times the true bucket length in the image.")

    def __post_init__(self) -> None:
        if self.split not in SPLITS:
            raise BadInput(f"--split '{self.split}': expected one of {', '.join(SPLITS)}")


def _score(kwargs: dict, inputs: list[Path], params: dict) -> None:
    """Print the tables (or --json); with -o also write the per-frame errors log (the stage)."""
    from cbtools.cli_util import invoke
    from cbtools.log import check_mcap_file
    from cbtools.stage import check_output, get_stage, make_config

    cfg = make_config(get_stage("score-pose"), params)
    if not inputs:
        raise BadInput("score-pose needs a truth log (then any estimate logs)")
    for p in inputs:
        check_mcap_file(p)
    output = kwargs["output"]
    if output is not None:
        check_output(output, inputs, kwargs["force"])
        figures = invoke("score-pose", inputs, output, params, force=kwargs["force"], quiet=True)
        from cbtools.pose.score import read_result

        result, report = read_result(output), figures["report"]
    else:
        from cbtools.pose.score import render, score_logs

        result = score_logs(inputs[0], inputs[1:], cfg.split, cfg.alpha).result
        report = render(result)
    typer.echo(json.dumps(result, indent=2, sort_keys=True, allow_nan=False) if kwargs["as_json"]
               else report)


def _imu_report(figures: dict, kwargs: dict) -> None:
    if not kwargs.get("quiet"):
        typer.echo(f"wrote {kwargs['output']}: " + ", ".join(f"{k}={v}" for k, v in figures.items()),
                   err=True)


def register(app: typer.Typer) -> None:
    """Add imu-pose and score-pose to the cbtools app."""
    from cbtools.cli_stage import Args, Option, stage_command

    stage_command(app, "imu-pose", ImuPoseConfig,
                  "Sensor-based pose (§2.4.3): forward kinematics of the four IMU orientations, "
                  "the cabin pin aligned to the truth, in the camera optical frame.",
                  inputs=Args.one("log", "A collected (or occluded) log with /imu/*, /tf and "
                                         "/camera/camera_info."), after=_imu_report)
    stage_command(app, "score-pose", ScorePoseConfig,
                  "Tables 2.3-2.6 and the Fig 2.21/2.22/2.25 numbers of pose estimates against "
                  "the truth; -o writes the per-frame errors.",
                  output="optional", run=_score,
                  inputs=Args.many("logs", "The truth (an annotated log) first, then estimate "
                                           "logs (any of /pose2d, /pose3d, /pose_imu, "
                                           "/pose_fused)."),
                  extra=[Option("as_json", bool, typer.Option(False, "--json",
                                                              help="Print one JSON object."),
                                None)])
