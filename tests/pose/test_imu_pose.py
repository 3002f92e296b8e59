"""imu-pose: forward kinematics of the IMU orientations against the TF truth (§2.4.3)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cbtools.log import LogReader, LogWriter
from cbtools.pose import constants as C
from cbtools.pose.annotate.logio import keypoints_optical
from cbtools.pose.estimates import read_keypoints
from cbtools.pose.imu.kinematics import (
    depends,
    imu_keypoints,
    joint_fits,
    orientations_at,
    root_frame,
)
from cbtools.sim.excavator import IMU_BODIES, make_rig
from cbtools.stage import run_stage

from cbtest import assert_clean_failure, run_cli

NOISE_FREE = {"gyro_noise": 0.0, "gyro_bias_rw": 0.0, "gyro_bias_init": 0.0, "accel_noise": 0.0,
                  "accel_bias_rw": 0.0, "accel_bias_init": 0.0, "attitude_noise": 0.0, "heading_drift": 0.0,
                  "heading_rw": 0.0, "mag_disturbance": 0.0, "dropout_rate": 0.0}


@pytest.fixture(scope="module", params=["excavator", "kuka-bucket"])
def clean(request, tmp_path_factory):
    """A noise-free collection (16 frames, 32 px, IMU at 20 Hz) and its IMU pose."""
    d = tmp_path_factory.mktemp("imu_" + request.param)
    log, est = d / "collected.mcap", d / "imu.mcap"
    run_stage("collect-excavator", [], log, dict(machine=request.param, frames=16, size=32,
                                                 triggers=8, imu_rate=20.0, joint_rate=2.0,
                                                 **NOISE_FREE), seed=3)
    run_stage("imu-pose", [log], est, {})
    return log, est


def truth_optical(log) -> dict[int, np.ndarray]:
    with LogReader(log) as r:
        return {m.log_time_ns: keypoints_optical(m.msg, "tf") for m in r.messages(C.TOPIC_TF)}


def estimate(path):
    with LogReader(path) as r:
        return read_keypoints(r, C.TOPIC_POSE_IMU, 3)


@pytest.mark.parametrize("machine", ["excavator", "kuka-bucket"])
def test_joint_fit_recovers_the_urdf_angles(machine):
    rig = make_rig(machine)
    rng = np.random.default_rng(1)
    q = rig.joint_angles(np.column_stack([rng.uniform(-np.pi, np.pi, 20), rng.uniform(-1.2, -0.4, 20),
                                          rng.uniform(-2.5, -1.2, 20), rng.uniform(-2.5, -1.0, 20)]))
    frames = rig.fk(q)
    bodies = [root_frame(rig)] + [rig.imu_frames[b] for b in IMU_BODIES]
    for i, fit in enumerate(joint_fits(rig)):
        M = np.einsum("nji,njk->nik", frames[bodies[i]][:, :3, :3], frames[bodies[i + 1]][:, :3, :3])
        got = fit.angle(M)
        assert np.allclose(np.angle(np.exp(1j * (got - q[rig.drive[i]]))), 0, atol=1e-9), fit.joint


def test_dependencies_follow_the_chain():
    for machine in ("excavator", "kuka-bucket"):
        assert depends(make_rig(machine)).tolist() == [-1, 1, 2, 3]


def test_noise_free_imu_matches_tf_truth(clean):
    """The FK of noise-free IMUs lands on the TF keypoints: < 1 mm, every frame, both rigs."""
    log, est = clean
    kp = estimate(est)
    truth = truth_optical(log)
    assert len(kp) == 16 and set(kp.t_ns.tolist()) == set(truth)
    err = np.linalg.norm(kp.xyz - np.stack([truth[int(t)] for t in kp.t_ns]), axis=2)
    assert err.max() < 1e-3, err.max()
    assert (kp.score == 1).all()
    assert np.isfinite(kp.xy).all()          # u, v from the camera info


def test_one_image_per_frame_at_the_image_time(clean):
    log, est = clean
    with LogReader(log) as r:
        images = [m.log_time_ns for m in r.messages(C.TOPIC_IMAGE)]
    with LogReader(est) as r:
        msgs = list(r.messages(C.TOPIC_POSE_IMU))
        prov = r.provenance()
    assert [m.log_time_ns for m in msgs] == images
    for m in msgs:
        assert m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec == m.log_time_ns
        assert m.msg.header.frame_id == C.CAMERA_OPTICAL_FRAME
    assert prov["stage"] == "imu-pose"


def test_common_heading_error_swings_the_arm_about_the_cabin_pin():
    """A yaw error on every IMU (a magnetic disturbance) turns the arm about the vertical
    through the aligned cabin pin: heights stay, horizontal radii stay, bearings turn."""
    rig = make_rig("excavator")
    q = rig.joint_angles(np.array([[0.4, -0.9, -1.7, -1.9]]))
    frames = rig.fk(q)
    R = {b: frames[rig.imu_frames[b]][:, :3, :3] for b in IMU_BODIES}
    root = frames[root_frame(rig)][:, :3, :3]
    cabin = rig.keypoint_positions(q)[:, 0]
    exact = imu_keypoints(rig, root, R, cabin)[0]
    eps = 0.05
    yaw = Rotation.from_rotvec([0, 0, eps]).as_matrix()
    drifted = imu_keypoints(rig, root, {b: yaw @ r for b, r in R.items()}, cabin)[0]
    d0, d1 = exact - exact[0], drifted - drifted[0]
    assert np.allclose(d0[:, 2], d1[:, 2], atol=1e-9)
    assert np.allclose(np.hypot(d0[:, 0], d0[:, 1]), np.hypot(d1[:, 0], d1[:, 1]), atol=1e-9)
    turn = np.arctan2(d1[1:, 1], d1[1:, 0]) - np.arctan2(d0[1:, 1], d0[1:, 0])
    assert np.allclose(np.angle(np.exp(1j * turn)), eps, atol=1e-9)


def test_orientations_at_interpolates_only_between_neighbours():
    t = np.array([0, 100, 200, 600, 700]) * 10**6                 # 10 Hz, a gap 200..600 ms
    q = Rotation.from_rotvec([[0, 0, a] for a in (0.0, 0.1, 0.2, 0.6, 0.7)]).as_quat()
    at = np.array([50, 200, 260, 400, 560, 650, 720, 900]) * 10**6
    R = orientations_at(at, t, q, max_gap=1.5)
    yaw = np.full(len(at), np.nan)
    ok = np.isfinite(R[:, 0, 0])
    yaw[ok] = Rotation.from_matrix(R[ok]).as_rotvec()[:, 2]
    # slerp 0.05; exact 0.2; 60 ms after the last sample before the gap: missing (> half a period);
    # in the gap: missing; 40 ms before the gap's end: that sample; slerp 0.65; 20 ms after the
    # last sample: held; 200 ms after: missing
    expect = [0.05, 0.2, np.nan, np.nan, 0.6, 0.65, 0.7, np.nan]
    assert np.allclose(yaw, expect, atol=1e-12, equal_nan=True)


def _drop(src, dst, topic: str, t0: int, t1: int) -> None:
    """Copy src to dst without the messages of topic in [t0, t1]."""
    with LogReader(src) as r, LogWriter(dst) as w:
        ids = {}
        for ch, m in r.raw_messages():
            if ch.topic == topic and t0 <= m.log_time <= t1:
                continue
            if ch.id not in ids:
                name, text = r.definition(ch.id)
                ids[ch.id] = w.raw_channel(ch.topic, name, text)
            w.write_raw(ids[ch.id], m.data, m.log_time, m.publish_time)


def test_missing_imu_is_nan_at_exactly_those_frames(clean, tmp_path):
    log, est = clean
    full = estimate(est)
    t5 = int(full.t_ns[5])
    holed, out = tmp_path / "holed.mcap", tmp_path / "imu.mcap"
    _drop(log, holed, C.imu_topic("stick"), t5 - 150_000_000, t5 + 150_000_000)
    run_stage("imu-pose", [holed], out, {})
    kp = estimate(out)
    bad = ~np.isfinite(kp.xyz).all(axis=2)
    expect = np.zeros_like(bad)
    expect[5, 2:] = True                           # stick_bucket and bucket_tip need the stick IMU
    assert (bad == expect).all(), np.argwhere(bad)
    assert (kp.score[bad] == 0).all() and (kp.score[~bad] == 1).all()
    assert np.allclose(kp.xyz[~bad], full.xyz[~bad], atol=1e-12)


def test_protocol_imu_points_are_missing(tmp_path):
    """On the occlusion protocol (IMU removed at points 4-6 and 13-16) the IMU keypoints are
    NaN at exactly those points; the cabin (truth-aligned) stays."""
    log, occ, out = tmp_path / "c.mcap", tmp_path / "o.mcap", tmp_path / "imu.mcap"
    run_stage("collect-excavator", [], log, dict(machine="kuka-bucket", frames=16, size=32,
                                                 triggers=16, repeat_task=True, imu_rate=20.0,
                                                 joint_rate=2.0, **NOISE_FREE), seed=2)
    run_stage("occlude", [log], occ, {})
    run_stage("imu-pose", [occ], out, {})
    kp = estimate(out)
    with LogReader(occ) as r:
        missing = {m.log_time_ns: bool(m.msg.imu_missing) for m in r.messages(C.TOPIC_OCCLUSION)}
    want = np.array([missing[int(t)] for t in kp.t_ns])
    assert want.sum() == 7
    nan = ~np.isfinite(kp.xyz[:, 1:]).all(axis=2)
    assert (nan == want[:, None]).all(), (nan, want)
    assert np.isfinite(kp.xyz[:, 0]).all()


def test_machine_flag_and_labels(clean, tmp_path):
    log, est = clean
    with LogReader(log) as r:
        machine = next(iter(r.messages(C.TOPIC_LABELS))).msg.machine
    out = tmp_path / "imu.mcap"
    r = run_cli("imu-pose", log, "-o", out, "--machine", machine)
    assert r.returncode == 0, r.stderr
    assert np.allclose(estimate(out).xyz, estimate(est).xyz, equal_nan=True)


def test_bad_inputs(annotated_no_imu, tmp_path):
    out = tmp_path / "imu.mcap"
    assert_clean_failure(run_cli("imu-pose", annotated_no_imu, "-o", out), "no IMU topic", out=out)
    assert_clean_failure(run_cli("imu-pose", annotated_no_imu, "-o", out, "--machine", "crane"),
                         "--machine", out=out)


@pytest.fixture
def annotated_no_imu(tmp_path):
    """A log with TF, camera info and labels but no IMU topics."""
    src = tmp_path / "c.mcap"
    run_stage("collect-excavator", [], src, {"frames": 2, "size": 16, "triggers": 2, "imu_rate": 5.0,
                                                 "joint_rate": 1.0}, seed=1)
    dst = tmp_path / "no_imu.mcap"
    with LogReader(src) as r, LogWriter(dst) as w:
        ids = {}
        for ch, m in r.raw_messages():
            if ch.topic.startswith(C.TOPIC_IMU_PREFIX):
                continue
            if ch.id not in ids:
                ids[ch.id] = w.raw_channel(ch.topic, *r.definition(ch.id))
            w.write_raw(ids[ch.id], m.data, m.log_time, m.publish_time)
    return dst
