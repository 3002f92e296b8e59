"""CTRL videos and scenes (cbtools.ctrl.videos: videos, logio, scene, stages): frame sampling, the
render-demos and make-scenes logs, and their bad input."""

from __future__ import annotations

import numpy as np
import pytest

from cbtools.ctrl import names as N
from cbtools.ctrl.videos.logio import read_scenes, read_videos, write_video
from cbtools.ctrl.videos.scene import TRAIN_CELLS, Scene, phase_scenes, random_scenes
from cbtools.ctrl.videos.videos import sample_video, video_times
from cbtools.errors import BadInput
from cbtools.log import LogWriter
from cbtools.sim import ceiling as C

from cbtest import assert_clean_failure, run_cli


def _demo_log(path, targets=((2, 0),), seed=0):
    """A small demonstration log as collect-demos writes it (/demos/<name>/ee_pose PoseStamped),
    from the tile-only expert with few samples (fast)."""
    from cbtools.lfd.demos.expert import ExpertStyle, expert_demo
    from cbtools.lfd.demos.logio import pose_msg

    rng = np.random.default_rng(seed)
    t0, demos = 0, []
    with LogWriter(path) as w:
        for k, target in enumerate(targets):
            d = expert_demo(C.site(target), None, rng, ExpertStyle(samples=(200, 300)), t0_ns=t0, arm=False)
            for tn, p in zip(d.t_ns, d.poses):
                w.write(f"/demos/d{k}/ee_pose", N.POSE_TYPE, pose_msg(tn, p), log_time_ns=int(tn))
            demos.append(d)
            t0 = int(d.t_ns[-1]) + 5_000_000_000
    return demos


def test_video_times_and_sampling_ends():
    rng = np.random.default_rng(0)
    t = np.sort(rng.integers(1_000, 9_000_000_000, 50)).astype(np.int64)
    t[0], t[-1] = 1_000, 9_000_000_000
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, 3:4])
    poses = np.c_[rng.normal(size=(50, 3)), q]
    tv, pv = sample_video(t, poses, 25)
    assert tv.dtype == np.int64 and len(tv) == 25 and np.all(np.diff(tv) > 0)
    assert tv[0] == t[0] and tv[-1] == t[-1]
    assert np.array_equal(tv, video_times(t, 25))
    assert np.allclose(pv[0], poses[0]) and np.allclose(pv[-1], poses[-1])
    assert np.allclose(np.linalg.norm(pv[:, 3:], axis=1), 1.0)
    # a frame exactly at a sample time is that sample; halfway: the position midpoint
    t2 = np.array([0, 10, 20], np.int64)
    p2 = np.array([[0, 0, 0, 0, 0, 0, 1], [1, 2, 3, 0, 0, 0, 1], [2, 2, 2, 0, 0, 1, 0]], float)
    tv2, pv2 = sample_video(t2, p2, 5)
    assert np.array_equal(tv2, [0, 5, 10, 15, 20])
    assert np.allclose(pv2[1, :3], [0.5, 1, 1.5]) and np.allclose(pv2[2], p2[1])
    assert np.allclose(pv2[3, 3:], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])   # half of 180 deg about z


def test_scene_message_round_trip():
    s = Scene("s3", 2, np.array([1.0, -0.5, 1.6]), (3, -1), "simple")
    msg = s.to_msg(5, ("iso",), 48, "make-scenes")
    back = Scene.from_msg(msg)
    assert back == s and np.allclose(back.start, s.start)


def test_phase_scenes():
    rng = np.random.default_rng(0)
    p1 = phase_scenes(1, 6, rng)
    assert [s.target for s in p1] == list(C.DEMO_TARGETS) * 2 and all(s.phase == 1 for s in p1)
    p2 = phase_scenes(2, 12, rng)
    assert [s.target for s in p2[:10]] == list(C.NEW_TARGETS[:10]) and all(s.phase == 2 for s in p2)
    assert [s.name for s in p2[:3]] == ["s0", "s1", "s2"]
    r = random_scenes(40, np.random.default_rng(1))
    assert all(s.target in TRAIN_CELLS for s in r) and r[0].name == "expert_0"
    again = random_scenes(40, np.random.default_rng(1))
    assert all(a == b and np.array_equal(a.start, b.start) for a, b in zip(r, again))
    p0 = phase_scenes(0, 40, np.random.default_rng(2))     # the learner's training scenes
    assert all(s.phase == 0 and s.target in TRAIN_CELLS and s.target not in C.NEW_TARGETS for s in p0)
    assert [s.name for s in p0[:2]] == ["s0", "s1"]


def test_render_demos_cli(tmp_path):
    demos = _demo_log(tmp_path / "demos.mcap")
    out = tmp_path / "videos.mcap"
    r = run_cli("render-demos", tmp_path / "demos.mcap", "--scenes", "1", "--frames", "5", "--size", "32",
                "--seed", "2", "-o", out)
    assert r.returncode == 0, r.stderr
    vids = read_videos(out)
    assert [v.name for v in vids] == ["d0", "expert_0"]
    d0 = vids[0]
    assert d0.scene.target == (2, 0) and d0.scene.phase == 0
    assert np.allclose(d0.scene.start, demos[0].poses[0, :3])
    assert d0.t_ns[0] == demos[0].t_ns[0] and d0.t_ns[-1] == demos[0].t_ns[-1]
    assert set(d0.frames) == {"iso", "bottom"} and d0.frames["iso"].shape == (5, 32, 32, 3)
    assert vids[1].scene.target in TRAIN_CELLS and vids[1].t_ns[0] > d0.t_ns[-1]
    from cbtools.log import LogReader

    with LogReader(out) as lr:
        topics = set(lr.topics())
        msgs = list(lr.messages([N.VIDEO_TOPIC.format(demo="d0", view="iso")]))
    assert N.VIDEO_INFO_TOPIC.format(demo="expert_0") in topics
    assert msgs[0].msg.header.frame_id == "iso_camera_optical" and msgs[0].msg.encoding == "rgb8"
    only_iso = read_videos(out, views=["iso"])
    assert set(only_iso[0].frames) == {"iso"}
    with pytest.raises(BadInput, match="view 'top'"):
        read_videos(out, views=["top"])


def test_render_demos_unknown_view(tmp_path):
    _demo_log(tmp_path / "demos.mcap")
    out = tmp_path / "v.mcap"
    r = run_cli("render-demos", tmp_path / "demos.mcap", "--views", "iso,top", "-o", out)
    assert_clean_failure(r, "top", out=out)


def test_render_demos_nothing_to_render(tmp_path):
    out = tmp_path / "v.mcap"
    r = run_cli("render-demos", "-o", out)
    assert_clean_failure(r, "--scenes", out=out)


def test_videos_without_scene_messages(tmp_path):
    path = tmp_path / "v.mcap"
    scene = Scene("a", 0, np.array([1.0, 0.0, 1.6]), (2, 0))
    frames = {"iso": np.zeros((2, 16, 16, 3), np.uint8)}
    with LogWriter(path) as w:
        write_video(w, "a", scene, np.array([0, 10]), frames, ("iso",), 16, "test")
        # a second video whose info message is missing
        from cbtools.ctrl.videos.logio import image_msg

        w.write(N.VIDEO_TOPIC.format(demo="b", view="iso"), N.IMAGE_TYPE,
                image_msg(frames["iso"][0], 100, "iso"), log_time_ns=100)
    with pytest.raises(BadInput, match="videos without scene messages"):
        read_videos(path)
    empty = tmp_path / "e.mcap"
    with LogWriter(empty) as w:
        w.write(N.VIDEO_TOPIC.format(demo="b", view="iso"), N.IMAGE_TYPE,
                image_msg(frames["iso"][0], 100, "iso"), log_time_ns=100)
    with pytest.raises(BadInput, match="no /video/<demo>/info"):
        read_videos(empty)


def test_frames_of_inconsistent_size(tmp_path):
    path = tmp_path / "v.mcap"
    scene = Scene("a", 0, np.array([1.0, 0.0, 1.6]), (2, 0))
    with LogWriter(path) as w:
        write_video(w, "a", scene, np.array([0, 10]), {"iso": np.zeros((2, 16, 16, 3), np.uint8)},
                    ("iso",), 16, "test")
        write_video(w, "b", scene, np.array([20, 30]), {"iso": np.zeros((2, 20, 20, 3), np.uint8)},
                    ("iso",), 20, "test")
    with pytest.raises(BadInput, match="one size"):
        read_videos(path)


def test_make_scenes_cli(tmp_path):
    out = tmp_path / "s.mcap"
    r = run_cli("make-scenes", "--phase", "2", "--n", "3", "--size", "24", "--seed", "1", "-o", out)
    assert r.returncode == 0, r.stderr
    scenes = read_scenes(out)
    assert [s.target for s, _ in scenes] == list(C.NEW_TARGETS[:3])
    assert all(s.phase == 2 for s, _ in scenes)
    assert scenes[0][1]["iso"].shape == (24, 24, 3) and set(scenes[0][1]) == {"iso", "bottom"}
    with pytest.raises(BadInput, match="no /scene/<k>/info"):
        read_scenes(_videos_only(tmp_path))


def _videos_only(tmp_path):
    path = tmp_path / "only_videos.mcap"
    scene = Scene("a", 0, np.array([1.0, 0.0, 1.6]), (2, 0))
    with LogWriter(path) as w:
        write_video(w, "a", scene, np.array([0, 10]), {"iso": np.zeros((2, 16, 16, 3), np.uint8)},
                    ("iso",), 16, "test")
    return path


def test_expert_videos_deterministic():
    from cbtools.ctrl.videos.videos import expert_videos

    a = expert_videos(2, np.random.default_rng(5), "realistic")
    b = expert_videos(2, np.random.default_rng(5), "realistic")
    assert [s.name for s, _, _ in a] == ["expert_0", "expert_1"]
    for (sa, ta, pa), (sb, tb, pb) in zip(a, b):
        assert sa == sb and np.array_equal(ta, tb) and np.array_equal(pa, pb)
        assert np.linalg.norm(pa[-1, :2] - C.cell_center(*sa.target)[:2]) < 0.02
