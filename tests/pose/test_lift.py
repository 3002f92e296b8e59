"""train-3d / infer-3d / train-fusion / fuse: real learning on the small annotated log, the EKF
stage on hand-made logs, log times, determinism, and bad inputs through the real CLI.

Also builds the golden-fixture inputs (until imu-pose and infer-2d exist, their outputs are
made here from the truth plus noise):

    .venv/bin/python tests/pose/test_lift.py --build-fixtures ANNOTATED.mcap
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cbtools.log import LogReader, LogWriter
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose.estimates import read_keypoints, write_estimates

from cbtest import assert_clean_failure, run_cli
from pose_logs import annotated, collected  # noqa: F401  (fixtures)

KP = len(C.KEYPOINTS)
SMALL_NET = {"width": 64, "epochs": 60, "batch": 64}
EXACT = {"noise_px": 0.0, "drop_p": 0.0, "corrupt_p": 0.0, "dropout": 0.0}


# ------------------------------------------------------------------ input logs made here

def _copy_camera(r: LogReader, w: LogWriter) -> None:
    for m in r.messages(C.TOPIC_CAMERA_INFO):
        w.write(C.TOPIC_CAMERA_INFO, M.CAMERA_INFO, m.msg, m.log_time_ns)


def make_est2d(ann: Path, out: Path, noise_px: float = 0.0, seed: int = 0, score: float = 0.9,
               low_score_rows=(), camera: bool = True) -> Path:
    """A stand-in infer-2d output: the annotation's 2D keypoints + noise on /pose2d/keypoints;
    in ``low_score_rows`` the bucket tip is displaced by 10 px with score 0.05 (covered)."""
    rng = np.random.default_rng(seed)
    with LogReader(ann) as r, LogWriter(out, force=True) as w:
        kp = read_keypoints(r, C.TOPIC_KEYPOINTS_2D, 2)
        kp.xy = kp.xy + rng.normal(0.0, noise_px, kp.xy.shape) if noise_px else kp.xy
        kp.score = np.where(np.isfinite(kp.xy).all(axis=2), score, 0.0)
        for i in low_score_rows:
            kp.xy[i, 3] += 10.0
            kp.score[i, 3] = 0.05
        write_estimates(w, C.TOPIC_POSE_2D, kp)
        if camera:
            _copy_camera(r, w)
    return out


def make_imu(ann: Path, out: Path, noise_m: float = 0.0, seed: int = 0, missing_rows=(),
             drift_m_per_frame: float = 0.0) -> Path:
    """A stand-in imu-pose output: the 3D truth + noise (+ a drift along x) on
    /pose_imu/keypoints, NaN with score 0 in ``missing_rows`` (all keypoints but the cabin)."""
    rng = np.random.default_rng(seed)
    with LogReader(ann) as r, LogWriter(out, force=True) as w:
        kp = read_keypoints(r, C.TOPIC_KEYPOINTS_3D, 3)
        xyz = kp.xyz + (rng.normal(0.0, noise_m, kp.xyz.shape) if noise_m else 0.0)
        xyz[:, 1:, 0] += drift_m_per_frame * np.arange(len(xyz))[:, None]
        for i in missing_rows:
            xyz[i, 1:] = np.nan
        kp.xyz = xyz
        kp.score = np.where(np.isfinite(xyz).all(axis=2), 1.0, 0.0)
        write_estimates(w, C.TOPIC_POSE_IMU, kp)
    return out


def make_kp3d(out: Path, topic: str, t_ns, xyz, score, run, is_val=None) -> Path:
    """A hand-made Keypoints3D log: xyz (T, K, 3) m, score (T, K), run (T,)."""
    from cbtools.pose.estimates import Keypoints

    t = np.asarray(t_ns, np.int64)
    kp = Keypoints(out, topic, t, np.full((len(t), KP, 2), np.nan), np.asarray(xyz, float),
                   np.asarray(score, float), np.zeros(len(t), bool) if is_val is None else is_val,
                   np.asarray(run, np.int64))
    with LogWriter(out, force=True) as w:
        write_estimates(w, topic, kp)
    return out


def _fused(path: Path, topic: str = C.TOPIC_POSE_FUSED):
    with LogReader(path) as r:
        return read_keypoints(r, topic, 3)


def _truth(ann: Path):
    with LogReader(ann) as r:
        return read_keypoints(r, C.TOPIC_KEYPOINTS_3D, 3)


def _err_mm(est, truth, rows) -> float:
    d = np.linalg.norm(est.xyz[rows] - truth.xyz[rows], axis=-1)
    return float(np.nanmean(d) * 1000)


# ------------------------------------------------------------------ tests

@pytest.fixture(scope="module")
def lifted(annotated, tmp_path_factory):
    """A lifting net overfitted on the truth 2D of the training split, and its inference."""
    from cbtools.stage import run_stage

    d = tmp_path_factory.mktemp("lift")
    model = d / "model3d.mcap"
    figures = run_stage("train-3d", [annotated], model, {**SMALL_NET, **EXACT, "epochs": 150}, seed=0)
    est2d = make_est2d(annotated, d / "est2d.mcap")
    est3d = d / "est3d.mcap"
    run_stage("infer-3d", [model, est2d], est3d, {})
    return model, est2d, est3d, figures


def test_train3d_overfits_far_below_the_mean_pose(annotated, lifted):
    model, _, est3d, figures = lifted
    truth = _truth(annotated)
    train = ~truth.is_val
    mean_pose = truth.xyz[train].mean(axis=0)
    baseline = float(np.linalg.norm(truth.xyz[train] - mean_pose, axis=-1).mean() * 1000)
    est = _fused(est3d, C.TOPIC_POSE_3D)
    err = _err_mm(est, truth, train)
    assert err < baseline / 5, (err, baseline)
    assert figures["train_error_mm"] < baseline / 5  # on the truth 2D, score 1
    with LogReader(model) as r:
        losses = [m.msg.position[0] for m in r.messages("/train/loss")]
        held = [m.msg.position[0] for m in r.messages("/train/val_loss")]
        rec = r.metadata()["cbtools.model"]
    assert len(losses) == 150 and losses[-1] < losses[0] / 20 and np.isfinite(held).all()
    extra = json.loads(rec["extra"])
    assert extra["coords"] == "camera" and extra["train_frames"] == int(train.sum())


def test_infer3d_keeps_log_times_split_and_projects(annotated, lifted):
    _, est2d, est3d, _ = lifted
    with LogReader(est2d) as r:
        src = read_keypoints(r, C.TOPIC_POSE_2D, 2)
    with LogReader(est3d) as r:
        times = [m.log_time_ns for m in r.messages(C.TOPIC_POSE_3D)]
        stamps = [m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec
                  for m in r.messages(C.TOPIC_POSE_3D)]
        frames = {m.msg.header.frame_id for m in r.messages(C.TOPIC_POSE_3D)}
    est = _fused(est3d, C.TOPIC_POSE_3D)
    assert times == src.t_ns.tolist() == stamps and frames == {C.CAMERA_OPTICAL_FRAME}
    assert est.is_val.tolist() == src.is_val.tolist() and est.run.tolist() == src.run.tolist()
    assert np.isfinite(est.xy).all()  # u, v from the camera info in the est2d log
    assert est.score.tolist() == src.score.tolist()


def test_infer3d_missing_keypoints(annotated, lifted, tmp_path):
    """A missing 2D keypoint: its 3D keypoint is missing, the others are still lifted; a frame
    with fewer than --min-keypoints is wholly missing. Without camera info, u, v are NaN."""
    from cbtools.stage import run_stage

    model, est2d, _, _ = lifted
    src = tmp_path / "holes.mcap"
    with LogReader(est2d) as r, LogWriter(src) as w:
        kp = read_keypoints(r, C.TOPIC_POSE_2D, 2)
        kp.xy[0, 3] = np.nan
        kp.xy[1, 1:] = np.nan
        kp.score = np.where(np.isfinite(kp.xy).all(axis=2), kp.score, 0.0)
        write_estimates(w, C.TOPIC_POSE_2D, kp)
    out = tmp_path / "out.mcap"
    figures = run_stage("infer-3d", [model, src], out, {"min_keypoints": 2})
    est = _fused(out, C.TOPIC_POSE_3D)
    assert np.isnan(est.xyz[0, 3]).all() and np.isfinite(est.xyz[0, :3]).all()
    assert np.isnan(est.xyz[1]).all() and (est.score[1] == 0).all()
    assert np.isnan(est.xy).all()  # no camera model in the inputs
    assert figures["frames_missing"] == 1 and figures["keypoints_missing"] == 5


def test_train3d_is_deterministic(annotated, tmp_path):
    from cbtools.model_log import read_model
    from cbtools.stage import run_stage

    params = {**SMALL_NET, "epochs": 5}
    a, b, c = (tmp_path / f"{n}.mcap" for n in "abc")
    run_stage("train-3d", [annotated], a, params, seed=3)
    run_stage("train-3d", [annotated], b, params, seed=3)
    run_stage("train-3d", [annotated], c, params, seed=4)
    sa, sb, sc = (read_model(p, "pose3d", "test").state_dict for p in (a, b, c))
    assert all(np.array_equal(sa[k].numpy(), sb[k].numpy()) for k in sa)
    assert not all(np.array_equal(sa[k].numpy(), sc[k].numpy()) for k in sa)


def test_fusion_learns_to_use_the_imu(annotated, tmp_path):
    """Vision 2D with 6 px noise, IMU 1 cm noise: on frames with fresh vision noise (so the
    net cannot have memorised them) the fused pose with the IMU is far better than the same
    net with the IMU missing (the branch masked)."""
    from cbtools.stage import run_stage

    est2d = make_est2d(annotated, tmp_path / "est2d.mcap", noise_px=6.0, seed=1)
    fresh = make_est2d(annotated, tmp_path / "fresh.mcap", noise_px=6.0, seed=7)
    imu = make_imu(annotated, tmp_path / "imu.mcap", noise_m=0.01, seed=2)
    no_imu = make_imu(annotated, tmp_path / "no_imu.mcap", missing_rows=range(32))
    model = tmp_path / "fusion.mcap"
    run_stage("train-fusion", [annotated, imu, est2d], model,
              {**SMALL_NET, "epochs": 200, "dropout": 0.0, "noise_px": 6.0}, seed=0)
    with_imu, without = tmp_path / "with.mcap", tmp_path / "without.mcap"
    f = run_stage("fuse", [model, fresh, imu], with_imu, {"method": "dnn"})
    run_stage("fuse", [model, fresh, no_imu], without, {"method": "dnn"})
    truth = _truth(annotated)
    rows = np.ones(len(truth), bool)
    e_with, e_without = _err_mm(_fused(with_imu), truth, rows), _err_mm(_fused(without), truth, rows)
    assert e_with < 0.8 * e_without, (e_with, e_without)
    assert f["frames"] == 32 and f["ms_per_frame"] > 0
    assert _fused(with_imu).t_ns.tolist() == truth.t_ns.tolist()


def test_ekf_stage_matches_fuse_ekf_per_run(tmp_path):
    """Hand-made vision and IMU logs over two runs: the stage is ekf.fuse_ekf on each run
    (restarted at the boundary), a low-score vision keypoint counts as missing, missing IMU
    falls back on vision, and the output keeps the frames' log times."""
    from cbtools.pose.fusion.ekf import fuse_ekf
    from cbtools.stage import run_stage

    rng = np.random.default_rng(0)
    T = 12
    t = (np.arange(T) * 100_000_000).astype(np.int64) + 10**9  # 10 Hz
    run = np.array([0] * 6 + [1] * 6)
    truth = np.cumsum(rng.normal(0, 0.05, (T, KP, 3)), axis=0) + [0.0, 0.0, 8.0]
    vision = truth + rng.normal(0, 0.05, truth.shape)
    imu = truth + 0.01 * np.arange(T)[:, None, None]  # drift
    vscore = np.full((T, KP), 0.9)
    vscore[2:4, 3] = 0.1  # covered bucket: below --min-score
    imu[7:9] = np.nan     # missing IMU
    iscore = np.where(np.isfinite(imu).all(axis=2), 1.0, 0.0)
    vis_log = make_kp3d(tmp_path / "vis.mcap", C.TOPIC_POSE_3D, t, vision, vscore, run)
    imu_log = make_kp3d(tmp_path / "imu.mcap", C.TOPIC_POSE_IMU, t, imu, iscore, run)
    out = tmp_path / "fused.mcap"
    q, r, p0 = 0.05, 0.04, 1e-4
    figures = run_stage("fuse", [vis_log, imu_log], out,
                        {"method": "ekf", "q": q, "r": r, "p0": p0, "min_score": 0.3})
    got = _fused(out)
    v = np.where((vscore >= 0.3)[..., None], vision, np.nan)
    want = np.concatenate([fuse_ekf(imu[:6], v[:6], 0.1, q, r, p0), fuse_ekf(imu[6:], v[6:], 0.1, q, r, p0)])
    assert got.t_ns.tolist() == t.tolist() and got.run.tolist() == run.tolist()
    assert np.allclose(got.xyz, want, atol=1e-12)
    # missing IMU, vision present: the output is the vision keypoint (vision predicts)
    assert np.allclose(got.xyz[7:9], vision[7:9], atol=1e-12)
    # covered bucket with IMU: the filter follows the IMU's displacement, not the vision
    assert np.allclose(got.xyz[2:4, 3] - got.xyz[1, 3], imu[2:4, 3] - imu[1, 3], atol=1e-12)
    assert got.score[2, 3] == 1.0 and got.score[7, 0] == pytest.approx(0.9)
    assert figures["vision_missing"] == 2 and figures["imu_missing"] == 8


def test_pipeline_keys_for_fuse_dnn_take_the_model_first(annotated, tmp_path):
    """A pipeline gives fuse --method dnn its model as inputs[0]; --model on the CLI does the
    same (so the model's hash is in the provenance and the cache key)."""
    from cbtools.stage import run_stage

    est2d = make_est2d(annotated, tmp_path / "est2d.mcap")
    imu = make_imu(annotated, tmp_path / "imu.mcap")
    model = tmp_path / "fusion.mcap"
    run_stage("train-fusion", [annotated, imu], model, {**SMALL_NET, "epochs": 2}, seed=0)
    out = tmp_path / "cli.mcap"
    r = run_cli("fuse", est2d, imu, "--method", "dnn", "--model", model, "-o", out)
    assert r.returncode == 0, r.stderr
    with LogReader(out) as rd:
        inputs = [i["path"] for i in rd.provenance()["inputs"]]
    assert inputs == [str(model), str(est2d), str(imu)]
    # the plain Fig 2.8 net (IMU through the branch only) runs through the same stages
    plain = tmp_path / "plain.mcap"
    run_stage("train-fusion", [annotated, imu], plain, {**SMALL_NET, "epochs": 2, "imu_skip": False}, seed=0)
    f = run_stage("fuse", [plain, est2d, imu], tmp_path / "plain_out.mcap", {"method": "dnn"})
    assert f["frames"] == 32


# ------------------------------------------------------------------ bad input (real CLI)

def _pose2d_model(path: Path) -> Path:
    from cbtools.model_log import write_model
    from cbtools.pose.hourglass.net import StackedHourglass

    arch = {"n_stacks": 1, "width": 8, "n_joints": 4, "depth": 1}
    with LogWriter(path) as w:
        write_model(w, "pose2d", arch, StackedHourglass(**arch).state_dict())
    return path


def _no_weights(path: Path) -> Path:
    with LogWriter(path) as w:
        w.metadata("cbtools.model", {"kind": "pose3d", "arch": json.dumps({"n_in": 12, "n_out": 12, "width": 8}),
                                     "extra": "{}"})
    return path


def _other_arch(path: Path) -> Path:
    from cbtools.model_log import write_model
    from cbtools.pose.lifting.net import LiftingNet

    arch = {"n_in": 8, "n_out": 12, "width": 8}
    with LogWriter(path) as w:
        write_model(w, "pose3d", arch, LiftingNet(**arch).state_dict())
    return path


def _other_names(est2d: Path, path: Path) -> Path:
    with LogReader(est2d) as r, LogWriter(path) as w:
        for m in r.messages(C.TOPIC_POSE_2D):
            msg = m.msg.to_dict()
            msg["names"] = ["head", "neck", "hip", "knee"]
            w.write(C.TOPIC_POSE_2D, M.KP2D, msg, m.log_time_ns)
    return path


def _all_validation(ann: Path, path: Path) -> Path:
    with LogReader(ann) as r, LogWriter(path) as w:
        for topic, schema in ((C.TOPIC_KEYPOINTS_2D, M.KP2D), (C.TOPIC_KEYPOINTS_3D, M.KP3D)):
            for m in r.messages(topic):
                msg = m.msg.to_dict()
                msg["is_validation"] = True
                w.write(topic, schema, msg, m.log_time_ns)
    return path


def test_bad_inputs_exit_2_with_one_sentence(annotated, lifted, tmp_path):
    model3d, est2d, est3d, _ = lifted
    out = tmp_path / "out.mcap"
    cases = [
        (("infer-3d", _pose2d_model(tmp_path / "m2d.mcap"), est2d), ("pose2d model", "infer-3d needs")),
        (("infer-3d", _no_weights(tmp_path / "nw.mcap"), est2d), ("without weights",)),
        (("infer-3d", _other_arch(tmp_path / "arch.mcap"), est2d), ("'n_in': 8", "infer-3d needs")),
        (("infer-3d", model3d, _other_names(est2d, tmp_path / "names.mcap")), ("keypoint names",)),
        (("infer-3d", model3d, annotated), (C.TOPIC_POSE_2D,)),
        (("train-3d", _all_validation(annotated, tmp_path / "val.mcap")), ("0 training frames",)),
        (("train-3d", est2d), (C.TOPIC_KEYPOINTS_3D,)),
        (("train-fusion", annotated), (C.TOPIC_POSE_IMU,)),
        (("fuse", est3d), (C.TOPIC_POSE_IMU, "fuse --method ekf")),
        (("fuse", est3d, "--method", "dnn"), ("needs --model",)),
        (("fuse", est3d, "--model", model3d), ("takes no model",)),
        (("fuse", est2d, "--method", "dnn", "--model", model3d), ("pose3d model", "fusion model")),
    ]
    for args, needles in cases:
        assert_clean_failure(run_cli(*args, "-o", out), *needles, out=out)


# ------------------------------------------------------------------ golden fixtures

def build_fixtures(ann: Path) -> None:
    """Inputs of fixtures/infer-3d, fixtures/fuse and fixtures/fuse-dnn from an annotated log
    (keypoint topics and camera info only, so they stay KB-sized), and their tiny models."""
    from cbtools.stage import run_stage

    root = Path(__file__).resolve().parents[2] / "fixtures"
    for name in ("infer-3d", "fuse", "fuse-dnn"):
        (root / name).mkdir(exist_ok=True)
    with LogReader(ann) as r:
        n = len(list(r.messages(C.TOPIC_KEYPOINTS_2D)))
    covered = [i for i in range(n) if i % 8 in (5, 6)]
    est2d = make_est2d(ann, root / "infer-3d" / "est2d.mcap", noise_px=1.0, seed=1, low_score_rows=covered)
    tiny = {"width": 16, "epochs": 30, "batch": 32}
    run_stage("train-3d", [ann], root / "infer-3d" / "model3d.mcap", tiny, seed=0, force=True)
    est3d = root / "fuse" / "est3d.mcap"
    run_stage("infer-3d", [root / "infer-3d" / "model3d.mcap", est2d], est3d, {}, force=True)
    missing = [i for i in range(n) if i % 8 in (2, 3, 6)]
    make_imu(ann, root / "fuse" / "imu.mcap", noise_m=0.005, seed=2, missing_rows=missing,
             drift_m_per_frame=0.002)
    (root / "fuse-dnn" / "est2d.mcap").write_bytes(est2d.read_bytes())
    (root / "fuse-dnn" / "imu.mcap").write_bytes((root / "fuse" / "imu.mcap").read_bytes())
    run_stage("train-fusion", [ann, root / "fuse" / "imu.mcap", est2d],
              root / "fuse-dnn" / "modelfusion.mcap", tiny, seed=0, force=True)


if __name__ == "__main__" and sys.argv[1:2] == ["--build-fixtures"]:
    build_fixtures(Path(sys.argv[2]))
