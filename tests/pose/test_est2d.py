"""train-2d / infer-2d (issue 12, §2.4.1): a real learning test, the crop/uncrop round trip
through the inference path, determinism, the estimate contract and the bad inputs."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from cbtools.log import LogReader, LogWriter
from cbtools.model_log import read_model, write_model
from cbtools.pose import constants as C
from cbtools.pose import messages as M
from cbtools.pose import train_core as T
from cbtools.pose.estimates import read_keypoints
from cbtools.pose.hourglass import crops, data, estimator
from cbtools.pose.hourglass.config import PRESET_NAMES
from cbtools.pose.hourglass.net import PRESETS
from cbtools.pose.lifting.net import LiftingNet
from cbtools.stage import run_stage

from cbtest import assert_clean_failure, run_cli
from pose_logs import annotated, collected  # noqa: F401  (session fixtures)

torch.set_num_threads(1)
TINY = {"stacks": 1, "width": 16, "threads": 1, "batch": 4}
"""A one-stack, 16-channel net at the cpu preset's sizes: seconds on one core."""


def scalars(path, topic):
    with LogReader(path) as r:
        return [(m.log_time_ns, float(m.msg.position[0])) for m in r.messages(topic)]


@pytest.fixture(scope="module")
def eight(tmp_path_factory):
    """Eight 64-px lab-rig frames, all in the training split."""
    d = tmp_path_factory.mktemp("est2d")
    run_stage("collect-excavator", [], d / "c.mcap",
              {"machine": "kuka-bucket", "frames": 8, "triggers": 8, "size": 64,
               "imu_rate": 10.0, "joint_rate": 2.0}, seed=3)
    run_stage("annotate", [d / "c.mcap"], d / "a.mcap", {"val_fraction": 0.0}, seed=0)
    return d / "a.mcap"


@pytest.fixture(scope="module")
def overfit(eight):
    """The tiny net trained 25 epochs (50 steps) on the eight frames, with augmentation; lr
    1e-3 instead of the seed's 2e-4 only so that it takes seconds."""
    out = eight.with_name("m8.mcap")
    run_stage("train-2d", [eight], out, {**TINY, "epochs": 25, "lr": 1e-3, "whole_image": 0.0,
                                         "eval_frames": 8}, seed=0)
    return out


def test_presets_are_the_nets_presets():
    assert set(PRESET_NAMES) == set(PRESETS)


def test_the_net_learns_eight_images(eight, overfit):
    """Heatmap loss falls and PCKb@0.5 on the training images reaches 100 %."""
    loss = [v for _, v in scalars(overfit, estimator.TOPIC_LOSS)]
    pck = [v for _, v in scalars(overfit, estimator.TOPIC_PCK)]
    assert len(loss) == len(pck) == 25
    assert [t for t, _ in scalars(overfit, estimator.TOPIC_LOSS)] == [e * estimator.EPOCH_NS for e in range(1, 26)]
    assert loss[-1] < 0.6 * loss[0], loss
    assert pck[0] < 60 and pck[-1] == 100.0, pck
    # the held-out curve exists but has no frames here
    assert all(np.isnan(v) for _, v in scalars(overfit, estimator.TOPIC_VAL_PCK))
    model = read_model(overfit, "pose2d", "infer-2d")
    assert model.extra["preset"] == "cpu" and model.extra["input_px"] == 128
    assert model.arch["n_stacks"] == 1 and len(model.extra["normalization"]["mean"]) == 3
    # the estimates of infer-2d land on the training keypoints in original-image px
    est = eight.with_name("e8.mcap")
    run_stage("infer-2d", [overfit, eight], est, {"threads": 1})
    with LogReader(est) as r, LogReader(eight) as a:
        e = read_keypoints(r, C.TOPIC_POSE_2D, 2)
        truth = read_keypoints(a, C.TOPIC_KEYPOINTS_2D, 2)
    assert np.array_equal(e.t_ns, truth.t_ns)
    assert estimator.pck(e.xy, data.Frames([None] * len(truth), truth.xy, truth.visibility, [])) == 100.0


class PerfectNet(torch.nn.Module):
    """Returns given heatmaps (N, K, H, W) as one stack, whatever the input."""

    def __init__(self, hm):
        super().__init__()
        self.hm = torch.from_numpy(hm)
        self.i = 0

    def forward(self, x):
        out = self.hm[self.i:self.i + len(x)][:, None]
        self.i += len(x)
        return out


@pytest.mark.parametrize("rotation, scale", [(0.0, 1.0), (25.0, 1.2)])
def test_crop_and_uncrop_land_on_the_same_pixels(rotation, scale):
    """Keypoints mapped into a crop, drawn as targets, decoded by the inference path
    (predict: DARK, heatmap -> crop -> image) come back within 0.1 px of where they were."""
    rng = np.random.default_rng(4)
    p = PRESETS["cpu"]
    geo = estimator.Geometry(p.input_px, p.heatmap_px, p.sigma, T.Normalization(np.zeros(3), np.ones(3)))
    xy = rng.uniform([30, 20], [90, 60], size=(5, 4, 2))
    boxes = [crops.crop_box(np.r_[xy[i].min(0) - 7.3, xy[i].max(0) + 4.1], (80, 120)) for i in range(5)]
    boxes[0] = data.whole_box((80, 120))
    ms = [crops.crop_transform(b, p.input_px, rotation, scale) for b in boxes]
    hm = np.stack([geo.target(crops.image_to_crop(xy[i], m)) for i, m in enumerate(ms)])
    x = np.zeros((5, 3, p.input_px, p.input_px), np.float32)
    got, score, _ = estimator.predict(PerfectNet(hm), geo, x, ms, batch=2, device="cpu")
    # where the whole Gaussian lies in the heatmap (2 px from its edges)
    h = np.stack([crops.crop_to_heatmap(crops.image_to_crop(xy[i], m), p.input_px, p.heatmap_px)
                  for i, m in enumerate(ms)])
    inner = ((h >= 2) & (h <= p.heatmap_px - 3)).all(axis=-1)
    assert inner.mean() > 0.7
    assert np.abs(got - xy)[inner].max() < 0.1
    assert (score[inner] > 0.75).all() and (score <= 1.0).all()  # the peak pixel of a sub-pixel Gaussian


def test_the_second_pass_box_matches_the_training_boxes():
    """box_calibration + Estimator.box_from give back the machine box from the keypoints."""
    xy = np.array([[[10.0, 40.0], [30.0, 10.0], [50.0, 30.0], [45.0, 50.0]]] * 3)
    bbox = np.array([5.0, 5.0, 60.0, 58.0])
    box = data.annotated_box(bbox, xy[0], np.full(4, 2), (64, 64), 1.25)
    frames = data.Frames([None] * 3, xy, np.full((3, 4), 2, np.uint8), [box] * 3)
    cal = data.box_calibration(frames)
    est = estimator.Estimator.__new__(estimator.Estimator)
    est.ratio, est.offset = cal["ratio"], np.array(cal["offset"])
    again = est.box_from(xy[0], (64, 64))
    assert again.cx == pytest.approx(box.cx) and again.cy == pytest.approx(box.cy)
    assert again.side == pytest.approx(box.side)


def test_same_seed_same_weights_and_estimates(annotated, collected, tmp_path):
    params = {**TINY, "epochs": 2, "eval_frames": 4}
    for name, seed in (("a", 1), ("b", 1), ("c", 2)):
        run_stage("train-2d", [annotated], tmp_path / f"{name}.mcap", params, seed=seed)
    a, b, c = (read_model(tmp_path / f"{n}.mcap", "pose2d", "test") for n in "abc")
    assert all(torch.equal(a.state_dict[k], b.state_dict[k]) for k in a.state_dict)
    assert not all(torch.equal(a.state_dict[k], c.state_dict[k]) for k in a.state_dict)
    assert scalars(tmp_path / "a.mcap", estimator.TOPIC_LOSS) == scalars(tmp_path / "b.mcap", estimator.TOPIC_LOSS)
    for name in ("e1", "e2"):
        run_stage("infer-2d", [tmp_path / "a.mcap", collected], tmp_path / f"{name}.mcap", {"threads": 1})
    with LogReader(tmp_path / "e1.mcap") as r1, LogReader(tmp_path / "e2.mcap") as r2:
        m1 = [(m.log_time, m.data) for _, m in r1.raw_messages()]
        m2 = [(m.log_time, m.data) for _, m in r2.raw_messages()]
    assert m1 == m2 and len(m1) == 32


def test_estimates_are_at_the_images_time_in_original_px(annotated, collected, tmp_path):
    model = tmp_path / "m.mcap"
    run_stage("train-2d", [annotated], model, {**TINY, "epochs": 1, "eval_frames": 2}, seed=0)
    for src, name in ((annotated, "ann"), (collected, "raw")):
        out = tmp_path / f"{name}.mcap"
        figures = run_stage("infer-2d", [model, src], out, {"threads": 1, "batch": 5})
        assert figures["frames"] == 32
        assert figures["two_pass"] == (32 if name == "raw" else 0)
        with LogReader(src) as r:
            images = [(m.log_time_ns, m.msg.header.stamp.sec, m.msg.header.stamp.nanosec,
                       m.msg.width, m.msg.height) for m in r.messages(C.TOPIC_IMAGE)]
            truth = read_keypoints(r, C.TOPIC_KEYPOINTS_2D, 2, required=False)
        with LogReader(out) as r:
            assert r.topics() == [C.TOPIC_POSE_2D]
            msgs = list(r.messages(C.TOPIC_POSE_2D))
            est = read_keypoints(r, C.TOPIC_POSE_2D, 2)
        assert [(m.log_time_ns, m.msg.header.stamp.sec, m.msg.header.stamp.nanosec) for m in msgs] == \
            [i[:3] for i in images]
        assert all(m.msg.image_topic == C.TOPIC_IMAGE for m in msgs)
        # px of the 64-px original image, not of the 128-px crop or the 32-px heatmap
        ok = np.isfinite(est.xy).all(axis=-1)
        assert ok.all() and (est.score > 0).all()
        assert (est.xy > -64).all() and (est.xy < 128).all()
        if truth is None:
            assert not est.is_val.any() and not est.run.any()
        else:
            assert np.array_equal(est.is_val, truth.is_val) and np.array_equal(est.run, truth.run)
            assert est.is_val.any()


# ----------------------------------------------------------------------------- bad input

def _synthetic(path, sides, compressed=None, is_val=True, keypoints=True):
    """A log of rgb8 images (side x side) and, optionally, their Keypoints2D."""
    with LogWriter(path) as w:
        for i, side in enumerate(sides):
            t = (i + 1) * 1_000_000
            if compressed is not None:
                w.write(C.TOPIC_IMAGE_COMPRESSED, M.COMPRESSED,
                        {"header": M.header(t, C.CAMERA_OPTICAL_FRAME), "format": "png",
                         "data": compressed}, log_time_ns=t)
            else:
                topic, schema, msg = M.rgb_message(np.full((side, side, 3), 90, np.uint8), t)
                w.write(topic, schema, msg, log_time_ns=t)
            if keypoints:
                uv = np.array([[2.0, 2.0], [4.0, 3.0], [5.0, 6.0], [6.0, 7.0]])
                ann = SimpleNamespace(uv=uv, visibility=np.full(4, 2), bbox=np.array([1.0, 1.0, 7.0, 7.0]),
                                      objpos=np.array([4.0, 4.0]), scale=0.03)
                w.write(C.TOPIC_KEYPOINTS_2D, M.KP2D, M.keypoints2d_message(t, ann, is_val, 0, f"{i}.png"),
                        log_time_ns=t)


@pytest.fixture(scope="module")
def tiny_model(eight):
    out = eight.with_name("tiny.mcap")
    run_stage("train-2d", [eight], out, {**TINY, "width": 4, "epochs": 1, "eval_frames": 1}, seed=0)
    return out


def test_train_2d_bad_inputs(collected, tmp_path):
    out = tmp_path / "m.mcap"
    r = run_cli("train-2d", collected, "-o", out)
    assert_clean_failure(r, "has no /pose/keypoints2d", "train-2d needs an annotated log (cbtools annotate)",
                         out=out)
    _synthetic(tmp_path / "val.mcap", [32] * 3, is_val=True)
    r = run_cli("train-2d", tmp_path / "val.mcap", "-o", out)
    assert_clean_failure(r, "no training-split frames", out=out)
    _synthetic(tmp_path / "small.mcap", [8] * 3, is_val=False)
    r = run_cli("train-2d", tmp_path / "small.mcap", "-o", out)
    assert_clean_failure(r, "a 8x8 px image", "at least 16 px", out=out)
    run_stage("annotate", [collected], tmp_path / "noimg.mcap", {"passthrough": False}, seed=0)
    r = run_cli("train-2d", tmp_path / "noimg.mcap", "-o", out)
    assert_clean_failure(r, "no images", out=out)
    r = run_cli("train-2d", collected, "-o", out, "--preset", "gpu")
    assert_clean_failure(r, "preset", out=out)


def test_infer_2d_bad_inputs(annotated, tiny_model, tmp_path):
    out = tmp_path / "e.mcap"
    # a model log without weights
    with LogWriter(tmp_path / "noweights.mcap") as w:
        w.metadata("cbtools.model", {"kind": "pose2d", "arch": '{"n_stacks": 1}', "extra": "{}"})
    r = run_cli("infer-2d", tmp_path / "noweights.mcap", annotated, "-o", out)
    assert_clean_failure(r, "without weights", out=out)
    # a 3D model
    with LogWriter(tmp_path / "m3d.mcap") as w:
        arch = {"n_in": 8, "n_out": 12, "width": 8, "blocks": 1}
        write_model(w, "pose3d", arch, LiftingNet(**arch).state_dict())
    r = run_cli("infer-2d", tmp_path / "m3d.mcap", annotated, "-o", out)
    assert_clean_failure(r, "a pose3d model; infer-2d needs a pose2d model", out=out)
    # no images: the model log itself
    r = run_cli("infer-2d", tiny_model, tiny_model, "-o", out)
    assert_clean_failure(r, "no images", out=out)
    # images too small, images that do not decode
    _synthetic(tmp_path / "small.mcap", [8, 8], keypoints=False)
    r = run_cli("infer-2d", tiny_model, tmp_path / "small.mcap", "-o", out)
    assert_clean_failure(r, "a 8x8 px image", "infer-2d needs images of at least 16 px", out=out)
    _synthetic(tmp_path / "broken.mcap", [1, 1], compressed=b"\x89PNG\r\n\x1a\nbroken", keypoints=False)
    r = run_cli("infer-2d", tiny_model, tmp_path / "broken.mcap", "-o", out)
    assert_clean_failure(r, "/camera/image_raw/compressed at 1000000 ns", "does not decode", out=out)


def test_an_absurd_annotated_box_falls_back_to_the_keypoints():
    xy = np.array([[10.0, 40.0], [30.0, 10.0], [50.0, 30.0], [45.0, 50.0]])
    vis = np.array([2, 2, 1, 0], np.uint8)
    kp_box = crops.crop_box(np.array([10.0, 10.0, 50.0, 40.0]), (64, 64), 1.25)  # vis 0 left out
    for bbox in ([0.0, 0.0, 1e300, 1e300], [np.nan] * 4, [200.0, 200.0, 210.0, 210.0]):
        assert data.annotated_box(np.array(bbox), xy, vis, (64, 64), 1.25) == kp_box
    assert data.annotated_box(np.full(4, np.nan), np.full((4, 2), np.nan), vis, (64, 64), 1.25) is None


@pytest.mark.parametrize("patch, match", [
    ({"input_px": 64}, "do not fit the net"),
    ({"keypoint_box": [1, 2]}, "needs pad .* and keypoint_box"),
    ({"normalization": {"mean": [0.5], "std": [1.0]}}, "expected 3 \\(RGB\\)"),
    ({"keypoints": ["a", "b", "c", "d"]}, "expected cabin, boom_stick"),
])
def test_a_model_record_that_does_not_describe_the_net_is_bad_input(eight, tiny_model, tmp_path, patch, match):
    from cbtools.errors import BadInput

    src = read_model(tiny_model, "pose2d", "test")
    with LogWriter(tmp_path / "m.mcap") as w:
        write_model(w, "pose2d", src.arch, src.state_dict, {**src.extra, **patch})
    with pytest.raises(BadInput, match=match):
        run_stage("infer-2d", [tmp_path / "m.mcap", eight], tmp_path / "o.mcap", {})
    assert not (tmp_path / "o.mcap").exists()
