"""The pose-dataset commands: each derived from its stage's config (cbtools/pose/config.py)."""

from __future__ import annotations

import typer

from cbtools.cli_stage import Args, stage_command
from cbtools.pose import est2d_config, imuscore_config, lift_config
from cbtools.pose.config import AnnotateConfig, CollectConfig, ImportConfig, OccludeConfig


def register(app: typer.Typer) -> None:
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
    for part in (est2d_config, lift_config, imuscore_config):
        part.register(app)
