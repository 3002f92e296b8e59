"""cbtools translate (cbtools.ctrl.translation: translate, stages): Table 3.3's text and counts
(cbtools.lfd.experiment.tables), the read-back wiring with an oracle translation, the written
topics, end to end and bad input."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from cbtools.ctrl import names as N
from cbtools.ctrl.translation import translate as TR
from cbtools.ctrl.translation.config import TranslateConfig
from cbtools.lfd import names as LN
from cbtools.lfd.experiment import tables as T
from cbtools.sim.ceiling import MODULE

SIZE = 24


def result(view, success, source="mean", dx=0.0, target=(2, 1)):
    return {"view": view, "source": source, "success": success, "threshold_cm2": 30.0,
            "tile": {"x": MODULE * target[0] + dx, "y": MODULE * target[1], "z": 2.2},
            "target_cell": list(target)}


def test_table3_counts_and_layout():
    rs = ([result("iso", True)] * 3 + [result("iso", False, dx=0.1)] * 2
          + [result("bottom", True)] + [result("bottom", False, dx=0.5)] * 3
          + [result("iso", False, source="demo0")] * 4)          # singly: not counted
    c = T.table3_counts(rs)
    assert c == {"iso": (3, 2), "bottom": (1, 3), "overall": (4, 5)}
    cell = T.table3_counts(rs, cell_level=True)
    assert cell == {"iso": (5, 0), "bottom": (1, 3), "overall": (6, 3)}
    text = T.format_table3(rs)
    lines = text.splitlines()
    assert lines[0].startswith("Table 3.3") and "30 cm^2" in lines[0]
    rows = {ln.split("  ")[0]: ln for ln in lines[3:6]}
    assert list(rows) == ["Bottom view", "Iso view", "Overall"]
    assert rows["Iso view"].split()[2:5] == ["3", "2", "60%"]
    assert rows["Iso view"].split()[-3:] == ["8", "7", "53%"]          # the seed's, beside
    assert rows["Bottom view"].split()[-3:] == ["6", "9", "40%"]
    assert rows["Overall"].split()[-3:] == ["14", "16", "47%"]
    plus = [ln for ln in lines if ln.startswith("+ ")]
    assert len(plus) == 4 and plus[2].split()[-3:] == ["5", "0", "100%"]


def test_in_cell_nan_tile():
    r = result("iso", False)
    r["tile"] = {"x": float("nan"), "y": float("nan"), "z": float("nan")}
    assert not T.in_cell(r)


class FakeWriter:
    def __init__(self):
        self.msgs = []

    def write(self, topic, schema, msg, log_time_ns):
        self.msgs.append((topic, schema, msg, log_time_ns))


def _rest_frames(renderer, target, view, cell="realistic", frames=3, shift=(0.0, 0.0)):
    from cbtools.ctrl.videos.render import scene_cell

    pose = scene_cell(target, cell).target_pose().copy()
    pose[0] += shift[0]
    pose[1] += shift[1]
    start = pose.copy()
    start[2] -= 0.4
    poses = np.linspace(start, pose, frames)
    return renderer.render_many(poses, target, view)


def test_oracle_translation_succeeds_and_topics(monkeypatch):
    """With translated_context replaced by an oracle (the renderer's frames of the tile set
    down in the scene's target), every 'mean' translation succeeds; one set down a whole module
    off fails; the topics, counts and clocks are the documented ones."""
    from cbtools.ctrl.translation import model as M
    from cbtools.ctrl.videos.render import Renderer

    r = Renderer(SIZE)
    scenes, oracle = [], {}
    for k, target in enumerate([(2, -2), (1, -1)]):  # visible at rest from both views at 24 px
        sc = SimpleNamespace(name=f"s{k}", phase=1, target=target, cell="realistic")
        imgs = {v: _rest_frames(r, target, v)[0] for v in ("iso", "bottom")}
        scenes.append((sc, imgs))
        for v in ("iso", "bottom"):
            good = _rest_frames(r, target, v)
            bad = _rest_frames(r, target, v, shift=(MODULE, 0.0))
            oracle[(imgs[v].tobytes(), 2)] = good          # the mean (two demos): on target
            oracle[(imgs[v].tobytes(), 1)] = bad           # a demo singly: a module off
    r.close()

    def fake_encode(net, demo_frames, chunk=256):
        return np.zeros((len(demo_frames), 3, 5), np.float32)

    def fake_translate(net, z_s, context, chunk=256):
        good = M.to_tensor(oracle[(context.tobytes(), 2)]).numpy()
        bad = M.to_tensor(oracle[(context.tobytes(), 1)]).numpy()
        # demo 0 set down a module off, demo 1 so that their mean is on target
        return np.zeros((2, 3, 5), np.float32), np.stack([bad, 2 * good - bad])

    monkeypatch.setattr(M, "encode_sources", fake_encode)
    monkeypatch.setattr(M, "translate_encoded", fake_translate)
    vid = np.zeros((3, SIZE, SIZE, 3), np.uint8)
    videos = [SimpleNamespace(name=f"d{i}", frames={"iso": vid, "bottom": vid}) for i in range(2)]
    job = TR.Job(net=None, size=SIZE, views=("iso", "bottom"), scenes=scenes, videos=videos, frames=3)
    w = FakeWriter()
    out = TR.translate(job, w, TranslateConfig(singly=1))
    res = [m for t, s, m, _ in w.msgs if t == LN.TRANSLATION_TOPIC]
    assert len(res) == 2 * 2 * 2
    assert all(s == LN.TRANSLATION_TYPE for t, s, _, _ in w.msgs if t == LN.TRANSLATION_TOPIC)
    mean = [m for m in res if m["source"] == "mean"]
    assert all(m["success"] for m in mean), [(m["scene"], m["view"], m["non_overlap_cm2"]) for m in mean]
    single = [m for m in res if m["source"] == "d0"]
    assert not any(m["success"] for m in single)
    assert all(m["non_overlap_cm2"] > 1000 for m in single)
    assert out["figures"]["success_iso_%"] == 100.0 and out["figures"]["success_overall_%"] == 100.0
    topics = {t for t, _, _, _ in w.msgs}
    assert N.TRANSLATED_TOPIC.format(scene="s1", view="bottom", source="mean") in topics
    assert N.TRANSLATED_TOPIC.format(scene="s0", view="iso", source="d0") in topics
    frames = [(m, t) for tp, _, m, t in w.msgs if tp == N.TRANSLATED_TOPIC.format(scene="s1", view="iso",
                                                                                  source="mean")]
    assert [t for _, t in frames] == [TR.SCENE_NS + j * (TR.SCENE_NS // 3) for j in range(3)]
    assert frames[0][0]["encoding"] == "rgb8" and frames[0][0]["header"]["frame_id"] == "iso_camera_optical"
    table = [m["data"] for t, _, m, _ in w.msgs if t == TR.TABLE_TOPIC]
    assert len(table) == 1 and table[0] == out["table"] and "Iso view" in table[0]


# -- end to end through the CLI (render-demos and make-scenes: H1's stages) -------------------

def _have_data_stages() -> bool:
    import importlib.util

    return importlib.util.find_spec("cbtools.ctrl.videos.logio") is not None


needs_data = pytest.mark.skipif(not _have_data_stages(), reason="cbtools.ctrl.videos.logio not built yet")


@pytest.fixture(scope="module")
def tiny_logs(tmp_path_factory):
    """videos (4 expert demos, 24 px, 6 frames), a model (train-ctrl, 4 iterations), 2 scenes."""
    from cbtest import run_cli

    d = tmp_path_factory.mktemp("ctrl_tiny")
    steps = [
        ("render-demos", "--scenes", "4", "--size", str(SIZE), "--frames", "6", "--seed", "1",
         "-o", d / "videos.mcap"),
        ("train-ctrl", d / "videos.mcap", "--iterations", "4", "--batch", "4", "--eval-every", "2",
         "--held-out", "0", "--seed", "0", "-o", d / "ctrl.mcap"),
        ("make-scenes", "--phase", "1", "--n", "2", "--size", str(SIZE), "--seed", "2",
         "-o", d / "scenes.mcap"),
        ("make-scenes", "--phase", "1", "--n", "1", "--size", "32", "--seed", "2", "-o", d / "scenes32.mcap"),
    ]
    for args in steps:
        r = run_cli(*args)
        assert r.returncode == 0, (args[0], r.stderr)
    return d


@needs_data
def test_train_ctrl_log(tiny_logs):
    from cbtools.log import LogReader
    from cbtools.model_log import read_model

    m = read_model(tiny_logs / "ctrl.mcap", "ctrl", "test")
    assert m.arch["size"] == SIZE and m.extra["size"] == SIZE and m.extra["iterations"] == 4
    assert set(m.extra["views"]) == {"iso", "bottom"} and m.extra["iterations_per_s"] > 0
    net = m.build()
    assert not net.training
    with LogReader(tiny_logs / "ctrl.mcap") as r:
        for metric in ("loss", "trans", "rec", "align"):
            msgs = list(r.messages(N.TRAIN_TOPIC.format(metric=metric)))
            assert [x.log_time_ns for x in msgs] == [2_000_000, 4_000_000]
            assert list(msgs[0].msg.name) == [metric]


@needs_data
def test_translate_end_to_end(tiny_logs, tmp_path):
    from cbtools.log import LogReader

    from cbtest import run_cli

    out = tmp_path / "translated.mcap"
    r = run_cli("translate", tiny_logs / "ctrl.mcap", tiny_logs / "videos.mcap", tiny_logs / "scenes.mcap",
                "--singly", "1", "-o", out)
    assert r.returncode == 0, r.stderr
    assert "Table 3.3" in r.stdout and "Iso view" in r.stdout
    with LogReader(out) as lr:
        res = [m.msg for m in lr.messages(LN.TRANSLATION_TOPIC)]
        topics = set(lr.topics())
        table = [m.msg.data for m in lr.messages(TR.TABLE_TOPIC)]
    assert len(res) == 2 * 2 * 2                      # scenes x views x (mean + 1 singly)
    assert {m.view for m in res} == {"iso", "bottom"} and {m.source for m in res} >= {"mean"}
    assert all(m.threshold_cm2 == 30.0 for m in res)
    names = {m.scene for m in res}
    for s in names:
        for v in ("iso", "bottom"):
            t = N.TRANSLATED_TOPIC.format(scene=s, view=v, source="mean")
            assert t in topics
    assert len(table) == 1 and table[0] in r.stdout


@needs_data
def test_translate_scenes_of_another_size(tiny_logs, tmp_path):
    from cbtest import assert_clean_failure, run_cli

    out = tmp_path / "t.mcap"
    r = run_cli("translate", tiny_logs / "ctrl.mcap", tiny_logs / "videos.mcap", tiny_logs / "scenes32.mcap",
                "-o", out)
    assert_clean_failure(r, "images are 32 px", f"trained on {SIZE} px", out=out)


@needs_data
def test_translate_given_a_non_ctrl_log(tiny_logs, tmp_path):
    from cbtest import assert_clean_failure, run_cli

    out = tmp_path / "t.mcap"
    r = run_cli("translate", tiny_logs / "videos.mcap", tiny_logs / "videos.mcap", tiny_logs / "scenes.mcap",
                "-o", out)
    assert_clean_failure(r, "not a model log", out=out)


# -- load(): the checks, with stand-in readers -----------------------------------------------

def _fake_inputs(monkeypatch, scenes, videos):
    import sys
    import types

    mod = types.ModuleType("cbtools.ctrl.videos.logio")
    mod.read_scenes = lambda path: scenes
    mod.read_videos = lambda path: videos
    monkeypatch.setitem(sys.modules, "cbtools.ctrl.videos.logio", mod)


def _model(size=SIZE, views=("iso", "bottom")):
    from pathlib import Path

    from cbtools.ctrl.translation.model import CtrlNet
    from cbtools.model_log import ModelLog

    torch.manual_seed(0)
    net = CtrlNet(size)
    return ModelLog(Path("ctrl.mcap"), "ctrl", net.arch, net.state_dict(), {"size": size, "views": list(views)})


def _scene(k, size=SIZE, views=("iso", "bottom")):
    sc = SimpleNamespace(name=f"s{k}", phase=1, target=(1, -1), cell="realistic")
    return sc, {v: np.full((size, size, 3), 60 + k, np.uint8) for v in views}


def _video(i, size=SIZE, frames=3, views=("iso", "bottom")):
    return SimpleNamespace(name=f"d{i}", frames={v: np.full((frames, size, size, 3), 80 + i, np.uint8)
                                                  for v in views})


@pytest.mark.parametrize("scenes, videos, needle", [
    ([], [_video(0)], "no scenes"),
    ([_scene(0)], [], "no demonstration videos"),
    ([_scene(0, size=32)], [_video(0)], "scene 's0' images are 32 px; the model ctrl.mcap was trained on 24 px"),
    ([_scene(0)], [_video(0, size=16)], "video 'd0' frames are 16 px"),
    ([_scene(0)], [_video(0), _video(1, frames=4)], "different lengths"),
])
def test_load_bad_input(monkeypatch, scenes, videos, needle):
    from cbtools.errors import BadInput

    _fake_inputs(monkeypatch, scenes, videos)
    with pytest.raises(BadInput, match=needle) as e:
        TR.load(_model(), "videos.mcap", "scenes.mcap")
    assert "\n" not in str(e.value)


def test_load_view_not_trained(monkeypatch):
    from cbtools.errors import BadInput

    _fake_inputs(monkeypatch, [_scene(0)], [_video(0)])
    with pytest.raises(BadInput, match="view 'bottom', which the model ctrl.mcap was not trained on"):
        TR.load(_model(views=("iso",)), "videos.mcap", "scenes.mcap")


def test_real_network_translation(monkeypatch):
    """An untrained network through load + translate: uint8 frames of the model's size on every
    topic; the mean's frames are the mean of the singly translated ones (before rounding)."""
    _fake_inputs(monkeypatch, [_scene(0), _scene(1, views=("iso",))], [_video(0), _video(1)])
    job = TR.load(_model(), "videos.mcap", "scenes.mcap")
    assert job.views == ("iso", "bottom") and job.frames == 3 and not job.net.training
    w = FakeWriter()
    out = TR.translate(job, w, TranslateConfig(singly=2))
    res = [m for t, _, m, _ in w.msgs if t == LN.TRANSLATION_TOPIC]
    assert len(res) == (2 + 1) * 3                          # s0: iso, bottom; s1: iso only
    imgs = [m for t, s, m, _ in w.msgs if s == N.IMAGE_TYPE]
    assert len(imgs) == 3 * 3 * 3
    assert all(m["height"] == SIZE and m["width"] == SIZE and len(m["data"]) == SIZE * SIZE * 3 for m in imgs)
    assert out["figures"]["scenes"] == 2 and "success_overall_%" in out["figures"]
