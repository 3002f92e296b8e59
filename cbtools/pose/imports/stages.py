"""The import-images stage: a thin adapter; heavy imports inside the function."""

from __future__ import annotations

from cbtools.pose.checks import one_input
from cbtools.pose.imports.config import ImportConfig
from cbtools.stage import StageContext, stage


@stage("import-images", config=ImportConfig, version="1", inputs="any")
def import_stage(ctx: StageContext, cfg: ImportConfig) -> dict:
    """A folder of annotated images (+ IMU CSV) -> the same log shape as a collection."""
    from cbtools.pose.imports.importer import import_folder

    folder = one_input(ctx, "image folder")
    with ctx.writer() as w:
        return import_folder(folder, w, cfg)
