"""The align / gc / reproduce / refine stages over real logs: topics, names, bad input."""

import json

import numpy as np
import pytest

from cbtools.errors import BadInput
from cbtools.lfd.demos.logio import POSE_COLS
from cbtools.lfd.gc.logio import POSE_TYPE, pose_msg
from cbtools.log import LogReader, LogWriter, read_frame
from cbtools.stage import run_stage

from lfd_synth import insertion_demos, write_demos_log


def one_channel_log(path, demo, topic="/tool/pose", frame="world"):
    with LogWriter(path) as w:
        for k, row in enumerate(demo):
            w.write(topic, POSE_TYPE, pose_msg(row, frame, k * 20_000_000), log_time_ns=k * 20_000_000)


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    d = tmp_path_factory.mktemp("lfd")
    write_demos_log(d / "demos.mcap", insertion_demos(3, n_raw=(300, 400, 350)))
    run_stage("align", [d / "demos.mcap"], d / "aligned.mcap", {"n": 120, "epsilon": 0.001})
    run_stage("gc", [d / "aligned.mcap"], d / "gc.mcap", {"object_size": [0.3, 0.3, 0.01]})
    return d


def test_align_output_topics_and_common_times(chain):
    with LogReader(chain / "aligned.mcap") as r:
        assert r.topics() == [f"/aligned/d{i}/ee_pose" for i in range(3)]
        assert {c.count for c in r.channels()} == {120}
    times = [read_frame(chain / "aligned.mcap", f"/aligned/d{i}/ee_pose")["log_time"].to_list()
             for i in range(3)]
    assert times[0] == times[1] == times[2] and len(set(times[0])) == 120


def test_gc_message_round_trip(chain):
    from cbtools.lfd.gc.logio import read_gc

    gc, info = read_gc(chain / "gc.mcap")
    assert gc.n == 120 and gc.demos.shape == (3, 120, 7) and info["frame_id"] == "world"
    assert info["demo_names"] == ["d0", "d1", "d2"]
    assert np.allclose(np.linalg.det(gc.frames), 1.0)
    assert gc.insertion_index in set(gc.critical_indices.tolist())
    # The message holds the whole GC: reproducing from it equals reproducing from the core's.
    from cbtools.lfd.gc.gc import build_gc
    from cbtools.lfd.reproduce.reproduce import reproduce

    aligned = np.stack([read_frame(chain / "aligned.mcap", f"/aligned/d{i}/ee_pose")
                        .select(POSE_COLS).to_numpy() for i in range(3)])
    core = build_gc(aligned, object_size=(0.3, 0.3, 0.01))
    assert np.allclose(core.frames, gc.frames, atol=1e-12) and np.array_equal(core.radii, gc.radii)
    p0 = gc.directrix[0] + [0.3, 0.0, -0.1]
    assert np.allclose(reproduce(core, p0, [0.5, 0, 1]), reproduce(gc, p0, [0.5, 0, 1]), atol=1e-9)


def test_reproduce_with_target_and_info(chain):
    out = chain / "traj.mcap"
    run_stage("reproduce", [chain / "gc.mcap"], out,
              {"start": "0.3,0.2,0.2", "target": [0.6, 0.0, 1.0], "method": "gco"}, seed=2)
    df = read_frame(out, "/trajectory/ee_pose")
    assert df["pose_position_x"][-1] == pytest.approx(0.6)
    with LogReader(out) as r:
        info = json.loads(next(iter(r.messages("/trajectory/info"))).msg.data)
    assert info["case"] == "vertex" and info["waypoints"] == df.height


def test_refine_stage_without_collision(chain, tmp_path):
    run_stage("reproduce", [chain / "gc.mcap"], tmp_path / "t.mcap", {"method": "gco"}, seed=0)
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps([{"lo": [5, 5, 5], "hi": [6, 6, 6]}]))
    res = run_stage("refine", [tmp_path / "t.mcap"], tmp_path / "r.mcap", {"cell_file": str(scene)})
    assert res == {"refined": False, "rho": None, "collides_before": False, "collides_after": False}


def test_single_channel_files_are_named_after_the_file(tmp_path):
    demos = insertion_demos(2, n_raw=(200, 260))
    one_channel_log(tmp_path / "alice.mcap", demos[0])
    one_channel_log(tmp_path / "bob.mcap", demos[1])
    run_stage("align", [tmp_path / "alice.mcap", tmp_path / "bob.mcap"], tmp_path / "a.mcap", {"n": 100})
    with LogReader(tmp_path / "a.mcap") as r:
        assert r.topics() == ["/aligned/alice/ee_pose", "/aligned/bob/ee_pose"]


@pytest.mark.parametrize("case, match", [
    ("one", r"need at least 2 demonstration\(s\).*found 1"),
    ("nan", r"bob\.mcap: topic '/tool/pose': position\.x of pose 4 is nan"),
    ("zero-quaternion", r"bob\.mcap: topic '/tool/pose': orientation of pose 9 has norm 0"),
    ("frames", r"different frames: .*alice\.mcap: topic '/tool/pose' has header\.frame_id 'world', "
               r".*bob\.mcap: topic '/tool/pose' has 'map'"),
    ("one-pose", r"bob\.mcap: topic '/tool/pose': has 1 poses; expected at least 2"),
])
def test_bad_input_names_file_topic_field(tmp_path, case, match):
    a, b = insertion_demos(2, n_raw=(300, 200))
    frame = "map" if case == "frames" else "world"
    if case == "nan":
        b[4, 0] = np.nan
    if case == "zero-quaternion":
        b[9, 3:] = 0.0
    if case == "one-pose":
        b = b[:1]
    one_channel_log(tmp_path / "alice.mcap", a)
    one_channel_log(tmp_path / "bob.mcap", b, frame=frame)
    inputs = [tmp_path / "alice.mcap"] + ([] if case == "one" else [tmp_path / "bob.mcap"])
    with pytest.raises(BadInput, match=match):
        run_stage("align", inputs, tmp_path / "out.mcap", {"n": 100})
    assert not (tmp_path / "out.mcap").exists() and not (tmp_path / "out.mcap.partial").exists()


def test_cli_exit_code_and_view(chain, tmp_path, cli):
    r = cli("gc", chain / "demos.mcap", "--topic", "/demos/*/ee_pose", "-o", tmp_path / "x.mcap")
    assert r.returncode == 2 and "not aligned" in r.stderr and "Traceback" not in r.stderr
    r = cli("view", chain / "gc.mcap", chain / "aligned.mcap", "--save", tmp_path / "gc.rrd")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "gc.rrd").stat().st_size > 10_000


def test_refine_stage_with_a_users_demonstration(chain, tmp_path):
    run_stage("reproduce", [chain / "gc.mcap"], tmp_path / "t.mcap", {"method": "gco"}, seed=0)
    scene = tmp_path / "scene.json"  # a duct across the way up
    scene.write_text(json.dumps([{"lo": [-0.15, -0.4, 0.45], "hi": [0.15, 0.0, 0.55]}]))
    new = insertion_demos(1, n_raw=(400,), seed=9)[0]
    new[:, 0] += 0.4 * np.clip((0.8 - new[:, 2]) / 0.1, 0.0, 1.0)  # the person goes round it
    one_channel_log(tmp_path / "person.mcap", new)
    res = run_stage("refine", [tmp_path / "t.mcap", tmp_path / "person.mcap"], tmp_path / "r.mcap",
                    {"cell_file": str(scene), "epsilon": 0.0005})
    assert res["refined"] and res["collides_before"] and not res["collides_after"]
    with LogReader(tmp_path / "r.mcap") as r:
        assert r.topics() == ["/refine/gc", "/refine/result", "/trajectory/ee_pose"]
    traj = read_frame(tmp_path / "r.mcap", "/trajectory/ee_pose")
    assert traj["pose_position_x"].max() > 0.35  # it went round


def test_refine_without_a_demo_log_asks_a_human_like_demonstrator():
    # Algorithm 4's human starts near the failed start, not on it, with its own noise (issue 11)
    from cbtools.lfd.demos.expert import refinement_demo
    from cbtools.sim import ceiling as C

    cell = C.site((3, 1), "realistic")
    start = np.array([1.55, 0.55, 1.65])
    demo = refinement_demo(cell, start, 1500, 0.04, np.random.default_rng(0))
    assert len(demo) >= 1700
    assert 0.005 < np.linalg.norm(demo[0, :3] - start) < 0.25
    again = refinement_demo(cell, start, 1500, 0.0, np.random.default_rng(0))
    assert np.linalg.norm(again[0, :3] - start) < 0.02          # tremor only
