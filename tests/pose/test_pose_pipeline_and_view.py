"""End to end: the CI variant of pipelines/excavator_dataset.toml, and its Rerun view."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cbtools.log import LogReader
from cbtools.pose import constants as C

ROOT = Path(__file__).resolve().parents[2]


# A small pipeline: ~1 min quiet, several times that on a loaded 2-core machine.
@pytest.mark.timeout(900)
def test_small_dataset_pipeline_and_view(tmp_path, cli):
    from cbtools.pipeline.runner import run_file

    runs = run_file(ROOT / "pipelines" / "excavator_dataset_small.toml", tmp_path, quiet=True)
    figures = {r.name: r.figures for r in runs}
    assert [r.status for r in runs] == ["ran"] * 7
    assert figures["lab"]["frames"] == figures["site"]["frames"] == 32
    assert figures["lab_annotated"]["validation"] > 0 and figures["occlusion"]["points"] == 32
    with LogReader(tmp_path / "occlusion.mcap") as r:
        assert r.require(C.TOPIC_KEYPOINTS_2D).count == 32       # ground truth kept
        assert r.require(C.TOPIC_OCCLUSION).count == 32
    rrd = tmp_path / "site.rrd"
    res = cli("view", tmp_path / "site_annotated.mcap", "--save", rrd)
    assert res.returncode == 0, res.stderr
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    if rerun:  # the rerun CLI ships with rerun-sdk: check the overlay entities exist
        out = subprocess.run([rerun, "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=120)
        text = out.stdout + out.stderr
        for part in ("keypoints", "skeleton", "bbox"):
            assert f"{C.TOPIC_IMAGE_COMPRESSED}/annotation/{part}" in text
        for series in ("boom/pitch/imu", "boom/pitch/truth", "bucket/yaw/imu"):
            assert f"/plots/imu_vs_truth/{series}" in text
