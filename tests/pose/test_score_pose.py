"""score-pose: hand-made estimates (the truth moved by known amounts) give those amounts back."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from cbtools.log import LogReader, LogWriter, Provenance
from cbtools.pose import constants as C
from cbtools.pose.estimates import read_keypoints, write_estimates
from cbtools.pose.scoring.logio import TOPIC_SUMMARY, read_result, score_logs
from cbtools.pose.tftree import TfTree
from cbtools.stage import run_stage

from cbtest import assert_clean_failure, run_cli
from pose_logs import annotated, collected  # noqa: F401  (fixtures)

TIP = C.KEYPOINTS.index("bucket_tip")
SHIFT_PX = np.array([3.0, 4.0])                 # a 5-px 2D error everywhere
WORLD_DX = np.array([0.03, 0.0, 0.0])           # the bucket tip 30 mm off along world X


def keypoints(path, topic, dims):
    with LogReader(path) as r:
        return read_keypoints(r, topic, dims)


def world_T_optical(path) -> dict[int, np.ndarray]:
    out = {}
    with LogReader(path) as r:
        for m in r.messages(C.TOPIC_TF):
            tree = TfTree("tf")
            tree.add_message(m.msg)
            out[m.log_time_ns] = tree.lookup(C.WORLD_FRAME, C.CAMERA_OPTICAL_FRAME)
    return out


def write(path, topic, kp, method=None):
    prov = Provenance(stage="fuse", params={"method": method}) if method else None
    with LogWriter(path, provenance=prov) as w:
        write_estimates(w, topic, kp)
    return path


def tip_moved(truth_log, kp3, d_world):
    T = world_T_optical(truth_log)
    xyz = kp3.xyz.copy()
    for i, t in enumerate(kp3.t_ns):
        xyz[i, TIP] += T[int(t)][:3, :3].T @ d_world
    return replace(kp3, xyz=xyz)


@pytest.fixture(scope="module")
def estimates(annotated, tmp_path_factory):
    d = tmp_path_factory.mktemp("score")
    k2 = keypoints(annotated, C.TOPIC_KEYPOINTS_2D, 2)
    k3 = keypoints(annotated, C.TOPIC_KEYPOINTS_3D, 3)
    est2 = write(d / "est2d.mcap", C.TOPIC_POSE_2D, replace(k2, xy=k2.xy + SHIFT_PX))
    est3 = write(d / "est3d.mcap", C.TOPIC_POSE_3D, tip_moved(annotated, k3, WORLD_DX))
    fused = write(d / "ekf.mcap", C.TOPIC_POSE_FUSED, k3, method="EKF")
    return d, est2, est3, fused


def test_tables_give_the_known_errors_back(annotated, estimates):
    _d, est2, est3, fused = estimates
    res = score_logs(annotated, [est2, est3, fused]).result
    k2 = keypoints(annotated, C.TOPIC_KEYPOINTS_2D, 2)
    k3 = keypoints(annotated, C.TOPIC_KEYPOINTS_3D, 3).aligned(k2.t_ns)
    test = k2.is_val
    assert res["split"] == "test" and res["frames_scored"] == int(test.sum()) > 0
    assert set(res["estimates"]) == {"vision2d", "vision", "ekf"}
    assert res["estimates"]["ekf"]["method"] == "ekf"

    # Table 2.3 by hand: 5 px; mm = 5 z / f; PCKb: 5 px within half the bucket's image length.
    with LogReader(annotated) as r:
        f = {m.log_time_ns: (m.msg.p[0] + m.msg.p[5]) / 2 for m in r.messages(C.TOPIC_CAMERA_INFO)}
    focal = np.array([f[int(t)] for t in k2.t_ns])[test]
    inside = (k2.visibility != C.VIS_OUTSIDE)[test]
    half_bucket = 0.5 * np.linalg.norm(k2.xy[test, 2] - k2.xy[test, 3], axis=1)
    t23 = res["table_2_3"]["vision2d"]
    for j, name in enumerate(C.KEYPOINTS):
        on = inside[:, j]
        assert t23["px"][name] == pytest.approx(5.0)
        assert t23["mm"][name] == pytest.approx(np.mean(5.0 * k3.xyz[test][on, j, 2] / focal[on] * 1000))
        assert t23["pck"][name] == pytest.approx(100.0 * np.mean(half_bucket[on] >= 5.0))
        assert t23["n"][name] == on.sum()
    assert t23["pck_all"] == pytest.approx(100.0 * np.mean(np.broadcast_to(
        half_bucket[:, None] >= 5.0, inside.shape)[inside]))
    assert res["table_2_4"]["vision2d"] == pytest.approx({"boom": 0.0, "stick": 0.0, "bucket": 0.0},
                                                         abs=1e-9)

    # Table 2.5: only the bucket tip is off, by 30 mm; the cabin is not scored.
    t25 = res["table_2_5"]["vision"]
    assert t25["mm"] == pytest.approx({"boom_stick": 0.0, "stick_bucket": 0.0, "bucket_tip": 30.0})
    assert t25["mm_all"] == pytest.approx(10.0)
    assert res["table_2_5"]["ekf"]["mm_all"] == pytest.approx(0.0, abs=1e-9)

    # Table 2.6: 30 mm along world X in every view group, nothing along Y and Z.
    modes = set(res["table_2_6"]["vision"])
    assert modes and modes <= {"stationary", "drone45", "drone70", "drone90"}
    for g in res["table_2_6"]["vision"].values():
        assert (g["x"], g["y"], g["z"]) == pytest.approx((30.0, 0.0, 0.0), abs=1e-6)
    assert res["protocol"] is None


def test_split_all_and_labels_of_repeats(annotated, estimates):
    _d, _est2, est3, _fused = estimates
    res = score_logs(annotated, [est3, est3], split="all").result
    assert res["split"] == "all" and res["frames_scored"] == res["frames"] == 32
    assert list(res["estimates"]) == ["vision", "vision-2"]
    train = score_logs(annotated, [est3], split="train").result
    assert train["frames_scored"] == 32 - score_logs(annotated, [est3]).result["frames_scored"]


@pytest.fixture(scope="module")
def protocol(tmp_path_factory):
    """The 16-point protocol on the lab rig (one repeat), its IMU pose and a vision estimate
    whose bucket is 20 mm off along world X."""
    d = tmp_path_factory.mktemp("protocol")
    c, o, a = d / "c.mcap", d / "o.mcap", d / "a.mcap"
    run_stage("collect-excavator", [], c, {"machine": "kuka-bucket", "frames": 16, "size": 32,
                                               "triggers": 16, "repeat_task": True, "imu_rate": 20.0,
                                               "joint_rate": 2.0}, seed=4)
    run_stage("occlude", [c], o, {})
    run_stage("annotate", [o], a, {"val_fraction": 0.0, "passthrough": True}, seed=0)
    imu = d / "imu.mcap"
    run_stage("imu-pose", [a], imu, {})
    vision = write(d / "vision.mcap", C.TOPIC_POSE_3D,
                   tip_moved(a, keypoints(a, C.TOPIC_KEYPOINTS_3D, 3), np.array([0.02, 0, 0])))
    return a, imu, vision


def test_protocol_figures(protocol):
    truth, imu, vision = protocol
    res = score_logs(truth, [imu, vision]).result
    assert res["split"] == "all"                      # no test frames: auto scores them all
    p = res["protocol"]
    assert p["points"] == list(range(1, 17)) and p["repeats"] == 1
    v = p["methods"]["vision"]
    assert v["x"] == pytest.approx([20.0] * 16) and v["y"] == pytest.approx([0.0] * 16, abs=1e-6)
    assert v["mean"]["xyz"] == pytest.approx(20.0 / 3)
    assert v["cumulative"]["x"] == pytest.approx(list(np.arange(1, 17) * 20.0))
    i = p["methods"]["imu"]
    gone = [4, 5, 6, 13, 14, 15, 16]
    assert [n for n, pt in zip(i["n"], p["points"]) if pt in gone] == [0] * 7
    assert all(i["x"][pt - 1] is None for pt in gone)
    assert all(i["x"][pt - 1] is not None for pt in p["points"] if pt not in gone)


def test_cli_json_and_errors_log(annotated, estimates, tmp_path):
    _d, est2, est3, fused = estimates
    r = run_cli("score-pose", annotated, est2, est3, fused, "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert set(res) == {"truth", "machine", "split", "frames", "frames_scored", "alpha",
                        "estimates", "table_2_3", "table_2_4", "table_2_4_3d", "table_2_5",
                        "table_2_6", "protocol"}
    assert set(res["table_2_3"]["vision2d"]) == {"px", "mm", "px_all", "mm_all", "pck", "pck_all", "n"}
    out = tmp_path / "errors.mcap"
    r2 = run_cli("score-pose", annotated, est2, est3, fused, "--json", "-o", out)
    assert r2.returncode == 0, r2.stderr
    assert json.loads(r2.stdout) == res == read_result(out)
    with LogReader(out) as lr:
        topics = set(lr.topics())
        assert {"/score/vision2d/error_px", "/score/vision/error_mm", "/score/vision/bucket_xyz_mm",
                "/score/ekf/error_mm", TOPIC_SUMMARY} <= topics
        tips = [m.msg.position[2] for m in lr.messages("/score/vision/error_mm")]
        assert lr.provenance()["stage"] == "score-pose"
    assert len(tips) == 32 and np.allclose(tips, 30.0)
    text = run_cli("score-pose", annotated, est2, est3, fused)
    assert text.returncode == 0
    for needle in ("Table 2.3", "PCKb@0.5", "Table 2.4", "Table 2.5", "Table 2.6", "3D Vision-based",
                   "Stick Bucket"):
        assert needle in text.stdout
    assert not (tmp_path / "x.mcap").exists()


def test_truth_log_may_carry_the_estimates(protocol):
    _truth, imu, _vision = protocol
    r = run_cli("score-pose", imu)       # no truth keypoints in an estimate log
    assert_clean_failure(r, "no truth keypoints")


def test_bad_inputs(annotated, collected, estimates, tmp_path):
    _d, _est2, est3, _fused = estimates
    out = tmp_path / "errors.mcap"
    assert_clean_failure(run_cli("score-pose", annotated, "-o", out), "no estimate topic", out=out)
    assert_clean_failure(run_cli("score-pose", collected, est3, "-o", out), "no truth keypoints", out=out)
    other = tmp_path / "other.mcap"
    k3 = keypoints(est3, C.TOPIC_POSE_3D, 3)
    with LogWriter(other) as w:
        from cbtools.pose import messages as M
        from cbtools.pose.estimates import keypoints3d_estimate
        msg = keypoints3d_estimate(int(k3.t_ns[0]), k3.xyz[0], k3.score[0])
        msg["names"] = ["a", "b", "c", "d"]
        w.write(C.TOPIC_POSE_3D, M.KP3D, msg, log_time_ns=int(k3.t_ns[0]))
    assert_clean_failure(run_cli("score-pose", annotated, other, "-o", out), "keypoint names", out=out)
    assert_clean_failure(run_cli("score-pose", annotated, est3, "--split", "val"), "split", "val")


def test_pipeline_stage_and_view(annotated, estimates, tmp_path):
    """As a pipeline stage (always given an output): headline figures, the printed report,
    and an errors log whose JointState series Rerun plots (cbtools view --save)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    _d, est2, est3, fused = estimates
    out = tmp_path / "errors.mcap"
    figs = run_stage("score-pose", [annotated, est2, est3, fused], out, {})
    assert figs["vision_3d_mm"] == pytest.approx(10.0) and figs["vision2d_pck"] is not None
    assert "Table 2.5" in figs["report"]
    rrd = tmp_path / "errors.rrd"
    r = run_cli("view", out, "--save", rrd)
    assert r.returncode == 0, r.stderr
    exe = Path(sys.executable).parent / "rerun"
    printed = subprocess.run([str(exe) if exe.exists() else shutil.which("rerun"), "rrd", "print",
                              str(rrd)], check=True, capture_output=True, text=True, timeout=120).stdout
    line = next(ln for ln in printed.splitlines() if "/score/vision/error_mm/position" in ln)
    assert "Scalars" in line


def test_pose_figures_script(protocol, tmp_path):
    """scripts/pose_figures.py draws Fig 2.21/2.22/2.25 from the JSON and from an errors log."""
    import subprocess
    import sys

    from cbtest import ROOT

    truth, imu, vision = protocol
    res = tmp_path / "score.json"
    r = run_cli("score-pose", truth, imu, vision, "--json")
    assert r.returncode == 0, r.stderr
    res.write_text(r.stdout)
    log = tmp_path / "errors.mcap"
    run_stage("score-pose", [truth, imu, vision], log, {})
    for src, prefix in ((res, "json_"), (log, "log_")):
        p = subprocess.run([sys.executable, str(ROOT / "scripts" / "pose_figures.py"), str(src),
                            "-o", str(tmp_path / "figs"), "--prefix", prefix],
                           check=False, capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        for name in ("fig_2_21_bucket_vision_imu", "fig_2_22_cumulative", "fig_2_25_fusion"):
            png = tmp_path / "figs" / f"{prefix}{name}.png"
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
