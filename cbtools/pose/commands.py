"""Typer commands of the pose-dataset stages: flags -> config -> cbtools.stage.run_stage."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from cbtools.cli_options import FORCE, OUT, QUIET
from cbtools.pose.imu import ImuParams


def register(app: typer.Typer) -> None:
    @app.command("collect-excavator")
    def collect_cmd(
        output: Path = OUT,
        machine: str = typer.Option("excavator", help="excavator | kuka-bucket"),
        frames: int = typer.Option(64, help="Images to collect."),
        size: int = typer.Option(256, help="Image side, px."),
        triggers: int = typer.Option(16, help="Trigger points per run (camera pose)."),
        camera_modes: str = typer.Option("", help="Comma list: stationary,drone45,drone70,drone90 "
                                         "(excavator) or arm (kuka-bucket); '' = all."),
        camera_pose: Optional[List[str]] = typer.Option(None, help="Fixed camera pose "
                                                        "X,Y,Z,yaw,pitch,roll (m, rad); repeatable."),
        vfov: float = typer.Option(50.0, help="Vertical field of view, deg."),
        randomize: bool = typer.Option(False, help="Domain randomisation (light, texture, colours, distractors)."),
        repeat_task: bool = typer.Option(False, help="Every run repeats the same work cycle."),
        image_format: str = typer.Option("raw", help="raw | png | jpeg."),
        joint_rate: float = typer.Option(50.0, help="Encoder rate, Hz."),
        workers: int = typer.Option(1, help="Rendering processes (shards by camera pose)."),
        imu_rate: float = typer.Option(ImuParams.rate_hz, help="IMU rate, Hz."),
        gyro_noise: float = typer.Option(ImuParams.gyro_noise, help="rad/s/sqrt(Hz)."),
        gyro_bias_rw: float = typer.Option(ImuParams.gyro_bias_rw, help="rad/s^2/sqrt(Hz)."),
        gyro_bias_init: float = typer.Option(ImuParams.gyro_bias_init, help="rad/s."),
        accel_noise: float = typer.Option(ImuParams.accel_noise, help="m/s^2/sqrt(Hz)."),
        accel_bias_rw: float = typer.Option(ImuParams.accel_bias_rw, help="m/s^3/sqrt(Hz)."),
        accel_bias_init: float = typer.Option(ImuParams.accel_bias_init, help="m/s^2."),
        attitude_noise: float = typer.Option(ImuParams.attitude_noise, help="rad."),
        heading_drift: float = typer.Option(ImuParams.heading_drift, help="rad/s while disturbed."),
        heading_rw: float = typer.Option(ImuParams.heading_rw, help="rad/sqrt(s)."),
        heading_recover_tau: float = typer.Option(ImuParams.heading_recover_tau, help="s."),
        mag_disturbance: float = typer.Option(ImuParams.mag_disturbance, help="Disturbed fraction, 0..1."),
        disturbance_duration: float = typer.Option(ImuParams.disturbance_duration, help="s."),
        dropout_rate: float = typer.Option(ImuParams.dropout_rate, help="Dropouts per s."),
        dropout_duration: float = typer.Option(ImuParams.dropout_duration, help="s."),
        seed: int = typer.Option(0, help="Seed: same seed, same log."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """Simulated collection rig (§2.5): images, camera info, TF, joint truth, IMUs."""
        from cbtools.cli_util import invoke

        params = {k: v for k, v in locals().items()
                  if k not in ("output", "seed", "force", "quiet", "invoke")}
        params["camera_pose"] = tuple(camera_pose or ())
        invoke("collect-excavator", [], output, params, force=force, seed=seed, quiet=quiet)

    @app.command("annotate")
    def annotate_cmd(
        log: Path = typer.Argument(..., help="A collect-excavator log."),
        output: Path = OUT,
        val_fraction: float = typer.Option(0.2, help="Fraction of runs (camera poses) for validation."),
        passthrough: bool = typer.Option(True, help="Copy the input's messages into the output."),
        seed: int = typer.Option(0, help="Seed of the train/validation split."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """2D/3D keypoints (visibility from segmentation + depth), bbox, objpos, scale; MPII/H36M files."""
        from cbtools.cli_util import invoke

        invoke("annotate", [log], output, {"val_fraction": val_fraction, "passthrough": passthrough},
               force=force, seed=seed, quiet=quiet)

    @app.command("occlude")
    def occlude_cmd(
        log: Path = typer.Argument(..., help="A collected (or annotated) log."),
        output: Path = OUT,
        points: int = typer.Option(16, help="Protocol points per repeat."),
        margin: float = typer.Option(0.15, help="Margin around the bucket, fraction of its size."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """§2.6.3 protocol: IMU missing at 4-6, bucket covered at 10-12, both at 13-16."""
        from cbtools.cli_util import invoke

        invoke("occlude", [log], output, {"points": points, "margin": margin}, force=force, quiet=quiet)

    @app.command("import-images")
    def import_cmd(
        folder: Path = typer.Argument(..., help="Folder of images (png/jpg)."),
        output: Path = OUT,
        annotations: str = typer.Option("", help="MPII-style JSON; default FOLDER/annotations_mpii.json."),
        imu_csv: str = typer.Option("", help="IMU CSV: t,imu,qx,qy,qz,qw,wx,wy,wz,ax,ay,az."),
        fps: float = typer.Option(10.0, help="Image rate when the annotation has no stamp_ns, Hz."),
        force: bool = FORCE, quiet: bool = QUIET,
    ):
        """A user's annotated images (+ IMU CSV) -> the log shape of a collection."""
        from cbtools.cli_util import invoke

        invoke("import-images", [folder], output,
               {"annotations": annotations, "imu_csv": imu_csv, "fps": fps}, force=force, quiet=quiet)
