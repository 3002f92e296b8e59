"""The pose commands: each derived from its stage's config (cbtools/pose/<method>/config.py)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from cbtools.cli_stage import Arg, Args, Option, stage_command
from cbtools.errors import BadInput
from cbtools.pose.annotate.config import AnnotateConfig
from cbtools.pose.collect.config import CollectConfig
from cbtools.pose.fusion.config import FuseConfig, TrainFusionConfig
from cbtools.pose.hourglass.config import Infer2DConfig, Train2DConfig
from cbtools.pose.imports.config import ImportConfig
from cbtools.pose.imu.config import ImuPoseConfig
from cbtools.pose.lifting.config import Infer3DConfig, Train3DConfig
from cbtools.pose.occlude.config import OccludeConfig
from cbtools.pose.scoring.config import ScorePoseConfig


def _fuse_inputs(kwargs: dict, inputs: list[Path], params: dict) -> list[Path]:
    """--model is the first input of fuse --method dnn (so its hash is in the provenance
    and the pipeline cache key, and a pipeline gives it as inputs[0])."""
    model = kwargs.get("model")
    method = params.get("method", "ekf")
    if method == "dnn":
        if model is None:
            raise BadInput("fuse --method dnn needs --model MODELFUSION.mcap (a train-fusion output)")
        return [model] + list(inputs)
    if model is not None:
        raise BadInput(f"--model {model}: fuse --method {method} takes no model; "
                       "--model is for --method dnn")
    return inputs


def _report(figures: dict, kwargs: dict) -> None:
    """The stage's figures (frames, errors, ms per frame) on stderr."""
    typer.echo(f"wrote {kwargs['output']}: " + ", ".join(f"{k}={v}" for k, v in figures.items()),
               err=True)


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
        from cbtools.pose.scoring.logio import read_result

        result, report = read_result(output), figures["report"]
    else:
        from cbtools.pose.scoring.logio import score_logs
        from cbtools.pose.scoring.report import render

        result = score_logs(inputs[0], inputs[1:], cfg.split, cfg.alpha).result
        report = render(result)
    typer.echo(json.dumps(result, indent=2, sort_keys=True, allow_nan=False) if kwargs["as_json"]
               else report)


def _imu_report(figures: dict, kwargs: dict) -> None:
    """`_report`, silent with --quiet (imu-pose has always honoured it; the others print)."""
    if not kwargs.get("quiet"):
        _report(figures, kwargs)


def register(app: typer.Typer) -> None:
    """Add every pose command to the cbtools app."""
    # the datasets
    stage_command(app, "collect-excavator", CollectConfig,
                  "Simulated collection rig (§2.5): images, camera info, TF, joint truth, IMUs.",
                  seed=True)
    stage_command(app, "annotate", AnnotateConfig,
                  "2D/3D keypoints (visibility from segmentation + depth), bbox, objpos, scale; "
                  "MPII/H36M files.",
                  inputs=Args.one("log", "A collect-excavator log."), seed=True)
    stage_command(app, "occlude", OccludeConfig,
                  "§2.6.3 protocol: IMU missing at 4-6, bucket covered at 10-12, both at 13-16.",
                  inputs=Args.one("log", "A collected (or annotated) log."))
    stage_command(app, "import-images", ImportConfig,
                  "A user's annotated images (+ IMU CSV) -> the log shape of a collection.",
                  inputs=Args.one("folder", "Folder of images (png/jpg)."))
    # the estimators (issue 12)
    stage_command(app, "train-2d", Train2DConfig,
                  "Train the stacked hourglass (§2.4.1) on the training split of annotated logs; "
                  "writes a model log (weights, per-epoch /train/* metrics).",
                  inputs=Args.many("data", "Annotated logs (cbtools annotate): images + "
                                           "/pose/keypoints2d."), seed=True)
    stage_command(app, "infer-2d", Infer2DConfig,
                  "2D keypoints of every image with a train-2d model: /pose2d/keypoints, px of "
                  "the original image, at the image's time.",
                  inputs=(Arg("model", "Model log from train-2d."),
                          Arg("images", "Log with /camera/image_raw or /camera/image_raw/compressed.")))
    stage_command(app, "train-3d", Train3DConfig,
                  "Train the lifting network (§2.4.2): 2D keypoints -> 3D in the camera frame.",
                  inputs=Args.many("inputs", "Annotated logs (each may be followed by its "
                                             "infer-2d output), joined on log time."),
                  seed=True, after=_report)
    stage_command(app, "infer-3d", Infer3DConfig,
                  "Lift /pose2d/keypoints to /pose3d/keypoints with a train-3d model.",
                  inputs=(Arg("model", "A train-3d model log."),
                          Arg("inputs", "infer-2d output (and optionally the log with "
                                        "/camera/camera_info), joined on log time.", many=True)),
                  after=_report)
    stage_command(app, "train-fusion", TrainFusionConfig,
                  "Train the DNN fusion (Fig 2.8): 2D estimate + IMU pose -> 3D.",
                  inputs=Args.many("inputs", "Annotated logs, each followed by its imu-pose "
                                             "(and optionally infer-2d) output; joined on log time."),
                  seed=True, after=_report)
    stage_command(app, "fuse", FuseConfig,
                  "Fuse vision and IMU poses (EKF or DNN) into /pose_fused/keypoints.",
                  inputs=Args.many("inputs", "Logs with the estimates (and camera info), "
                                             "joined on log time."),
                  extra=[Option("model", Path | None, typer.Option(
                      None, "--model", help="train-fusion model log (--method dnn only)."), None)],
                  prepare=_fuse_inputs, after=_report)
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
