"""Configs and commands of train-3d, infer-3d, train-fusion and fuse (issue 12); light: no
torch at import."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import typer

from cbtools.cli_stage import Arg, Args, Option, stage_command
from cbtools.errors import BadInput
from cbtools.params import param

SOURCES_2D = ("auto", "truth", "estimate")
METHODS = ("ekf", "dnn")


@dataclass(frozen=True)
class _TrainLift:
    epochs: int = param(100, min=1, max=100_000)
    """Passes over the training split (the learning rate decays per step, see --decay-steps)."""
    batch: int = param(64, min=2, max=65_536)
    """Training frames per step."""
    width: int = param(1024, min=8, max=8192)
    """Units of each linear layer (§2.4.2 / Martinez et al.: 1024)."""
    blocks: int = param(2, min=1, max=8)
    """Residual blocks ("repeated twice", §2.4.2)."""
    dropout: float = param(0.5, min=0.0, max=0.99)
    """Dropout after every linear layer (§2.4.2: 0.5)."""
    lr: float = param(2e-3, min=0.0, min_exclusive=True, max=1.0)
    """Adam's starting learning rate (§2.4.4: 2e-3)."""
    decay_rate: float = param(0.96, min=0.0, min_exclusive=True, max=1.0)
    """Exponential decay: the learning rate is multiplied by this every --decay-steps steps."""
    decay_steps: int = param(100, min=1, max=10_000_000)
    """Steps per --decay-rate factor. Martinez et al.'s 0.96 per 100,000 steps ends their
    ~4.8M-step run at 0.14x; a 2,000-frame split at batch 64 takes 32 steps per epoch, so 100
    steps ends 100 epochs (3,200 steps) at 0.27x."""
    source_2d: str = param("auto", choices=SOURCES_2D)
    """2D input: auto (a dataset's /pose2d/keypoints where it has one, else the annotation
    /pose/keypoints2d), truth (the annotation, Martinez-style) or estimate (/pose2d/keypoints)."""
    noise_px: float = param(2.0, min=0.0, max=1000.0)
    """Gaussian noise added to the training 2D keypoints, px of the original image (std; 2 px
    suits the 256-px lab images, scale it with the image size)."""
    drop_p: float = param(0.05, min=0.0, max=1.0)
    """Chance a training keypoint is dropped (missing, score 0)."""
    corrupt_p: float = param(0.05, min=0.0, max=1.0)
    """Chance a training keypoint is displaced far with a low score (< 0.3)."""


@dataclass(frozen=True)
class Train3DConfig(_TrainLift):
    """train-3d: the lifting network of §2.4.2."""

    drop_p: float = param(0.0, min=0.0, max=1.0)
    """Chance a training keypoint is dropped (missing, score 0); 0 as Martinez et al. (on a
    400-frame lab set 0.02 with --corrupt-p 0.02 raised the held-out error by a third)."""
    corrupt_p: float = param(0.0, min=0.0, max=1.0)
    """Chance a training keypoint is displaced far with a low score (< 0.3)."""


@dataclass(frozen=True)
class TrainFusionConfig(_TrainLift):
    """train-fusion: the lifting network with the IMU branch (Fig 2.8)."""

    drop_p: float = param(0.1, min=0.0, max=1.0)
    """Chance a training 2D keypoint, and separately an IMU keypoint, is dropped (missing)."""
    corrupt_p: float = param(0.15, min=0.0, max=1.0)
    """Chance a training keypoint is displaced far with a low score (< 0.3): a covered bucket."""
    imu_drop_p: float = param(0.3, min=0.0, max=1.0)
    """Chance the whole IMU input of a training frame is masked, so the net learns both cases."""
    imu_skip: bool = True
    """Also add the IMU pose to the output where present, so the net learns a correction to it
    (--no-imu-skip: the IMU enters through the Fig 2.8 branch only)."""


@dataclass(frozen=True)
class Infer3DConfig:
    min_keypoints: int = param(2, min=1, max=4)
    """Fewest 2D keypoints a frame needs; below it the whole 3D estimate is missing. A
    missing 2D keypoint enters the net as the training mean with score 0, and its 3D
    keypoint is written missing (NaN, score 0)."""


@dataclass(frozen=True)
class FuseConfig:
    method: str = param("ekf", choices=METHODS)
    """ekf: filterpy EKF of /pose3d/keypoints (update) and /pose_imu/keypoints (predict);
    dnn: the train-fusion network on /pose2d/keypoints and /pose_imu/keypoints (needs --model)."""
    min_score: float = param(0.3, min=0.0, max=1.0)
    """ekf: a vision keypoint with a lower score counts as missing (a covered bucket)."""
    q: float = param(0.01, min=0.0, max=100.0)
    """ekf: IMU displacement noise, m/sqrt(s): Q = q^2 dt per frame. 0.01: about 0.5 degree
    of orientation error on a 1.2 m link per second (frames of the rigs are ~1.3 s apart)."""
    r: float = param(0.085, min=0.0, min_exclusive=True, max=100.0)
    """ekf: vision keypoint noise per axis, m (std). 0.085: the seed's lab 3D error, 144.65 mm
    (Table 2.5), over sqrt(3) axes; set it from train-3d's held_out_error_mm / sqrt(3)."""
    p0: float = param(4e-4, min=0.0, max=1e4)
    """ekf: variance of the first IMU sample of a run, m^2 (0 means r^2). 4e-4 (20 mm std): the
    IMU pose is accurate at the start of a trajectory (§2.4.3), its base aligned to the truth."""
    min_keypoints: int = param(2, min=1, max=4)
    """dnn: fewest 2D keypoints for a vision input; below it the frame's vision is missing."""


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


def register(app: typer.Typer) -> None:
    """Add this part's stage commands to the cbtools app."""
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
