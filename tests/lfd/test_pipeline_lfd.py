"""End to end: the CI variant of the ceiling-tile pipeline, its table, its view; CLI bad input."""

from pathlib import Path

import numpy as np
import pytest

from cbtools.lfd import names as N
from cbtools.log import LogReader, read_frame

ROOT = Path(__file__).resolve().parents[2]
PIPELINE_S = 900
"""Bound on the small pipeline (the run_dir fixture): ~60 s on a quiet 2-core machine (151 s
on a new user's), ~200 s at load 8, a loaded machine 3-4x slower still; past it the test
fails in one line saying the machine is too slow."""
# pytest-timeout counts a test's set-up, so whichever test runs first pays for the module
# fixture: every test that uses it gets the fixture's bound plus its own 300 s
uses_pipeline = pytest.mark.timeout(PIPELINE_S + 300)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from conftest import run_cli

    out = tmp_path_factory.mktemp("lfd")
    res = run_cli("run", ROOT / "pipelines" / "ceiling_tile_lfd_small.toml", "--out", out, "--quiet",
                  timeout=PIPELINE_S)
    assert res.returncode == 0, res.stderr
    return out, res.stdout


@uses_pipeline
def test_pipeline_prints_the_papers_table(run_dir):
    _, stdout = run_dir
    assert "Table 3.4" in stdout and "Table 3.5" in stdout
    for row in ("GCO (several critical orientations)", "GCO (one critical orientation)", "GCOT", "GCT"):
        assert row in stdout


@uses_pipeline
def test_experiment_log_holds_every_trial(run_dir):
    out, _ = run_dir
    log = out / "experiment.mcap"              # the realistic cell (default)
    with LogReader(log) as r:
        counts = {c.topic: c.count for c in r.channels()}
        prov = r.provenance()
        table = [m.msg.data for m in r.messages(N.TABLE_TOPIC)]
    # small protocol: 3 GCs x 3 starts; 2 starts x 2 targets; the seed's rows and our extra ones
    for m, n in (("gc", 9), ("gco1", 9), ("gco", 9), ("gco1_min", 9), ("gc_level", 9), ("gct", 4), ("gcot", 4),
                 ("gcot_refined", 4), ("gct_level", 4)):
        assert counts[N.TRIAL_TOPIC.format(method=m)] == n
        assert counts[N.SUMMARY_TOPIC.format(method=m)] == 1
    assert prov["stage"] == "lfd-experiment" and prov["params"]["starts"] == 3
    assert prov["params"]["cell"] == "realistic"
    assert table and "GCOT" in table[0] and "[realistic cell]" in table[0]
    for name in ("experiment", "experiment_simple"):
        for m in ("gc", "gco", "gcot", "gcot_refined"):
            res = read_frame(out / f"{name}.mcap", f"/trials/{m}/result")
            # whatever a row scores, every failure says why
            assert set(res.filter(~res["success"])["failure_reason"].to_list()) <= {
                "collision", "arm_collision", "threshold", "unreachable"}
            assert not res["refined"].any() if m != "gcot_refined" else True
        row = read_frame(out / f"{name}.mcap", "/trials/gco/summary").row(0, named=True)
        assert row["successes"] + row["collisions"] + row["arm_collisions"] + row["threshold"] \
            + row["unreachable"] == row["trials"]
    simple = out / "experiment_simple.mcap"
    assert read_frame(simple, "/trials/gco/result")["success"].mean() >= 0.9
    refined = read_frame(simple, "/trials/gcot_refined/result")
    assert refined["refined"].sum() >= 1        # target (3, 1) has a duct beside it
    assert refined["success"].mean() >= 0.8


@uses_pipeline
def test_single_cell_chain_succeeds(run_dir):
    out, _ = run_dir
    trial = read_frame(out / "cell_trial.mcap", "/trials/gco/result")
    # the realistic cell (default): the arm-aware demonstrator's way in is one the whole arm can
    # follow, and so is the GCO trajectory learnt from it (links and gripper checked)
    assert trial["success"].to_list() == [True], trial.select(["failure_reason", "collided_with"])
    assert trial["non_overlap_cm3"][0] <= 30.0
    joints = read_frame(out / "cell_joints.mcap", "/trajectory/joint_states")
    assert len(joints) == 1500
    demos = read_frame(out / "demos.mcap", "/demos/cell2_0_0/ee_pose")
    assert 2000 <= len(demos) <= 6000 and set(demos["header_frame_id"]) == {"world"}


@uses_pipeline
def test_view_of_the_trials(run_dir, tmp_path):
    from conftest import run_cli

    out, _ = run_dir
    rrd = tmp_path / "trials.rrd"
    res = run_cli("view", out / "experiment.mcap", "--save", rrd)
    assert res.returncode == 0, res.stderr
    assert rrd.stat().st_size > 10_000


def test_trials_are_coloured_by_outcome():
    from cbtools.view import lfd_sim

    class Rec:
        def __init__(self):
            self.calls = []

        def log(self, path, item):
            self.calls.append((path, item))

        def __getattr__(self, name):
            import rerun

            return getattr(rerun, name)

    class P:
        def __init__(self, x, y, z):
            self.x, self.y, self.z = x, y, z

    class Msg:
        trial, success, failure_reason = 7, False, "collision"
        start, target, target_cell = P(1.0, 0.0, 1.6), P(1.2, 0.0, 2.205), [2, 0]

    rec = Rec()
    lfd_sim.draw_trial(rec, "/trials/gc/result", Msg(), 0)
    paths = [p for p, _ in rec.calls]
    assert "/trials/gc/result/7/path" in paths and "/trials/gc/result/7/start" in paths
    start = dict(rec.calls)["/trials/gc/result/7/start"]
    colors = np.asarray(start.colors.as_arrow_array().to_pylist())
    assert colors.size and lfd_sim.outcome_color("collision") != lfd_sim.outcome_color("")


def test_cli_bad_inputs(tmp_path):
    from conftest import run_cli

    res = run_cli("collect-demos", "-o", tmp_path / "d.mcap", "--targets", "9,9")
    assert res.returncode == 2 and "outside the grid" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "d.mcap").exists() and not (tmp_path / "d.mcap.partial").exists()
    res = run_cli("collect-demos", "-o", tmp_path / "d.mcap", "--targets", "2;0")
    assert res.returncode == 2 and "IX,IY" in res.stderr
    res = run_cli("ik", ROOT / "fixtures" / "ik" / "golden.mcap", "-o", tmp_path / "j.mcap")
    assert res.returncode == 2 and "no PoseStamped topic matches" in res.stderr
    # a path the arm cannot reach: reported by ik, recorded by evaluate, never a crash
    res = run_cli("ik", ROOT / "fixtures" / "ik" / "input.mcap", "--topic", "/*/ee_pose", "-o", tmp_path / "j.mcap")
    assert res.returncode == 0 and "unreachable" in res.stderr
    with LogReader(tmp_path / "j.mcap") as r:
        assert r.require("/far/ik_unreachable").count == 120 and "/trajectory/ik_unreachable" not in r.topics()
    # the fixture's path is feasible on the simple cell (on the realistic one the arm meets
    # the grid: arm_collision)
    res = run_cli("evaluate", tmp_path / "j.mcap", "-o", tmp_path / "t.mcap", "--method", "gco",
                  "--min-success", "90", "--cell", "simple")
    assert res.returncode == 1 and "below --min-success" in res.stderr
    far = read_frame(tmp_path / "t.mcap", "/trials/gco/result")
    assert sorted(far["failure_reason"].to_list()) == ["", "unreachable"]
    res = run_cli("evaluate", tmp_path / "j.mcap", "-o", tmp_path / "t2.mcap", "--method", "gco")
    assert res.returncode == 0, res.stderr
    far = read_frame(tmp_path / "t2.mcap", "/trials/gco/result")
    assert sorted(far["failure_reason"].to_list()) == ["arm_collision", "unreachable"]


def test_experiment_refuses_mixed_frames_and_too_few_demos(tmp_path):
    from conftest import run_cli

    from cbtools.lfd.demos.logio import pose_msg
    from cbtools.log import LogWriter

    pose = np.array([1.2, 0.0, 2.2, 0, 0, 0, 1.0])
    log = tmp_path / "mixed.mcap"
    with LogWriter(log) as w:
        for k, frame in enumerate(("world", "base_link")):
            for i in range(3):
                msg = pose_msg(i + 1, pose)
                msg["header"]["frame_id"] = frame
                w.write(f"/demos/d{k}/ee_pose", N.POSE_TYPE, msg, log_time_ns=i + 1)
    res = run_cli("lfd-experiment", log, "-o", tmp_path / "x.mcap")
    assert res.returncode == 2 and "different frames" in res.stderr and "Traceback" not in res.stderr
    one = tmp_path / "one.mcap"
    with LogWriter(one) as w:
        for i in range(3):
            w.write("/demos/d0/ee_pose", N.POSE_TYPE, pose_msg(i + 1, pose), log_time_ns=i + 1)
    res = run_cli("lfd-experiment", one, "-o", tmp_path / "y.mcap")
    assert res.returncode == 2 and "at least two demonstrations" in res.stderr
    assert not (tmp_path / "y.mcap").exists()
