"""End to end: pipelines/excavator_pose_small.toml (every estimator of issue 12 on tiny data),
the seed's tables it prints, score-pose --json on its outputs, and the Rerun view of them."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cbtools.pose import constants as C

ROOT = Path(__file__).resolve().parents[2]


# A small pipeline: ~1 min quiet, several times that on a loaded 2-core machine.
@pytest.mark.timeout(900)
def test_small_pose_pipeline_tables_and_view(tmp_path, cli):
    from cbtools.pipeline.runner import run_file

    runs = {r.name: r for r in run_file(ROOT / "pipelines" / "excavator_pose_small.toml", tmp_path,
                                        quiet=True)}
    assert all(r.status == "ran" for r in runs.values()), {n: r.status for n, r in runs.items()}
    assert {"model2d", "model3d", "modelfusion"} <= set(runs)   # names other tools read
    lab = runs["score_lab"].figures["report"]
    for table in ("Table 2.3", "PCKb@0.5", "Table 2.4", "Table 2.5", "3D Vision-based", "Sensor-based"):
        assert table in lab, table
    assert "Table 2.6" in runs["score_site"].figures["report"]
    assert "45°" in runs["score_site"].figures["report"]   # drone view angles
    protocol = runs["score_occlusion"].figures["report"]
    assert "Fig 2.21/2.22/2.25" in protocol and "Cumulative" in protocol

    res = cli("score-pose", tmp_path / "occlusion.mcap", tmp_path / "est3d_occlusion.mcap",
              tmp_path / "imu_occlusion.mcap", tmp_path / "ekf_occlusion.mcap",
              tmp_path / "dnn_occlusion.mcap", "--json")
    assert res.returncode == 0, res.stderr
    result = json.loads(res.stdout)
    methods = result["protocol"]["methods"]
    assert {"vision", "imu", "ekf", "dnn"} <= set(methods)
    assert len(methods["dnn"]["x"]) == 16
    # IMU missing at points 4-6 and 13-16 of the protocol: no IMU error there, EKF still has one
    assert all(n == 0 for n in methods["imu"]["n"][3:6] + methods["imu"]["n"][12:16])
    assert all(n > 0 for n in methods["ekf"]["n"])

    rrd = tmp_path / "pose.rrd"
    res = cli("view", tmp_path / "occlusion.mcap", tmp_path / "est2d_occlusion.mcap",
              tmp_path / "est3d_occlusion.mcap", tmp_path / "imu_occlusion.mcap",
              tmp_path / "dnn_occlusion.mcap", "--save", rrd)
    assert res.returncode == 0, res.stderr
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    if rerun:  # the estimates' skeletons over the image, in the camera frame
        out = subprocess.run([rerun, "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=120)
        text = out.stdout + out.stderr
        for topic in (C.TOPIC_POSE_2D, C.TOPIC_POSE_3D, C.TOPIC_POSE_IMU, C.TOPIC_POSE_FUSED):
            assert f"{C.TOPIC_IMAGE_COMPRESSED}/estimates{topic}/skeleton" in text, topic
        for topic in (C.TOPIC_POSE_3D, C.TOPIC_POSE_IMU, C.TOPIC_POSE_FUSED):
            assert f"{topic}/skeleton" in text, topic
