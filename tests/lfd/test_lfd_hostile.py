"""Hostile inputs to the LfD stages (issue 8): each is refused up front with exit 2 and one
sentence naming the file / topic / field, no traceback and no output left behind; work is
bounded by stated limits (cbtools.lfd.checks) before it starts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cbtools.errors import BadInput
from cbtools.lfd import checks as K
from cbtools.lfd.gc.logio import GC_TYPE, POSE_TYPE, pose_msg
from cbtools.log import LogReader, LogWriter, stamp
from cbtools.stage import get_stage, make_config, run_stage

from cbtest import FIXTURES, run_cli
from cbtest import assert_clean_failure as clean_failure
from lfd_synth import insertion_demos, write_demos_log

GC_LOG = FIXTURES / "gc" / "golden.mcap"
JOINTS_LOG = FIXTURES / "ik" / "golden.mcap"
TRAJ_LOG = FIXTURES / "reproduce" / "golden.mcap"


# ------------------------------------------------------------------------------ builders
def poses_log(path, topics: dict, frame="world", period_ns=20_000_000, schema=POSE_TYPE):
    with LogWriter(path) as w:
        for topic, rows in topics.items():
            for k, row in enumerate(rows):
                t = k * period_ns
                msg = pose_msg(row, frame, t) if schema == POSE_TYPE else {"data": "x"}
                w.write(topic, schema, msg, log_time_ns=t)
    return path


def gc_dict():
    with LogReader(GC_LOG) as r:
        return next(iter(r.messages("/gc/cylinder"))).msg.to_dict()


def gc_log(path, mutate):
    d = gc_dict()
    mutate(d)
    with LogWriter(path) as w:
        w.write("/gc/cylinder", GC_TYPE, d, log_time_ns=0)
    return path


def joints_rows():
    from cbtools.log import read_frame

    df = read_frame(JOINTS_LOG, "/trajectory/joint_states")
    return list(df["name"][0]), np.array(df["position"].to_list(), float)


def joints_log(path, q, names, topic="/trajectory/joint_states"):
    with LogWriter(path) as w:
        for k, row in enumerate(q):
            t = 1_000_000_000 + k * 10_000_000
            w.write(topic, "sensor_msgs/msg/JointState",
                    {"header": {"stamp": stamp(t), "frame_id": ""}, "name": list(names),
                     "position": np.asarray(row, float), "velocity": [], "effort": []}, log_time_ns=t)
    return path


# ------------------------------------------------------------------------------ 1 evaluate
@pytest.mark.parametrize("case", ["nan", "inf", "all-nan", "too-few-positions", "too-few-names",
                                  "outside-limits"])
def test_evaluate_refuses_bad_joints(tmp_path, case):
    names, q = joints_rows()
    q = q.copy()
    needles = ["joint_states"]
    if case == "nan":
        q[7, 2] = np.nan
        needles += ["A3", "log_time 1070000000 ns", "nan"]
    elif case == "inf":
        q[3, 0] = np.inf
        needles += ["A1", "inf"]
    elif case == "all-nan":
        q[:] = np.nan
        needles += ["A1", "log_time 1000000000 ns", "nan"]
    elif case == "too-few-positions":
        q = q[:, :4]
        needles += ["4 position(s)", "expected 6"]
    elif case == "too-few-names":
        names, q = names[:5], q[:, :5]
        needles += ["has joints", "robot kr120"]
    else:
        q[9, 1] = 0.5   # A2's range is [-2.44, -0.087] rad
        needles += ["A2", "joint limits"]
    src = joints_log(tmp_path / "joints.mcap", q, names)
    out = tmp_path / "trials.mcap"
    clean_failure(run_cli("evaluate", src, "-o", out), str(src), *needles, out=out)


def test_evaluate_core_never_scores_nan_joints_a_success():
    from cbtools.lfd.execution import evaluate as E
    from cbtools.sim import ceiling as C

    _, q = joints_rows()
    q = q.copy()
    q[5] = np.nan
    (r,) = E.evaluate_trials([E.Trial("gco", 0, C.site((2, 0)), q)])
    assert not r.success and r.failure_reason == "unreachable" and r.n_unreachable == 1


@pytest.mark.parametrize("flag,value,needle", [("--processes", "0", "processes"),
                                               ("--processes", str(10**6), "MAX_PROCESSES"),
                                               ("--threshold-cm3", "-1", "threshold_cm3"),
                                               ("--min-success", "250", "min_success"),
                                               ("--target", "99,0", "outside the grid")])
def test_evaluate_flags(tmp_path, flag, value, needle):
    out = tmp_path / "trials.mcap"
    clean_failure(run_cli("evaluate", JOINTS_LOG, "-o", out, flag, value), needle, out=out)


# ------------------------------------------------------------------------------ 2 GC messages
def _q0(d, key, k):
    d[key][k] = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}


def _set(d, key, k, v):
    a = np.array(d[key], float)
    a[k] = v
    d[key] = a


GC_CASES = {
    "zero-norm-frame": (lambda d: _q0(d, "frames", 3), "frames[3] has norm 0"),
    "zero-norm-mean-orientation": (lambda d: _q0(d, "mean_orientations", 0), "mean_orientations[0]"),
    "empty-directrix": (lambda d: d.update(directrix=[]), "directrix has 0 point(s)"),
    "one-point-directrix": (lambda d: d.update(directrix=d["directrix"][:1]), "directrix has 1 point(s)"),
    "too-few-radii": (lambda d: d.update(radii=d["radii"][:-1]), "radii has 959 entries; expected 960"),
    "too-few-angles": (lambda d: d.update(angles=d["angles"][:4]), "angles has 4 entries"),
    "non-uniform-angles": (lambda d: _set(d, "angles", 3, 0.1), "uniform samples"),
    "critical-index-out-of-range": (lambda d: _set(d, "critical_indices", -1, 10_000),
                                    "critical_indices holds 10000"),
    "critical-indices-unsorted": (lambda d: d.update(critical_indices=d["critical_indices"][::-1].copy()),
                                  "ascending"),
    "insertion-index-out-of-range": (lambda d: d.update(insertion_index=60), "insertion_index is 60"),
    "frames-length": (lambda d: d.update(frames=d["frames"][:-2]), "frames has 58 entries; expected 60"),
    "areas-length": (lambda d: d.update(areas=d["areas"][:10]), "areas has 10 entries"),
    "critical-orientations-length": (lambda d: d.update(critical_orientations=d["critical_orientations"][:3]),
                                     "critical_orientations has 3 entries"),
    "demos-length": (lambda d: d.update(demos=d["demos"][:-5]), "demos has 1255 values"),
    "one-demo": (lambda d: d.update(demos=d["demos"][:420]), "demos holds 1 demonstration"),
    "section-points-length": (lambda d: d.update(section_points=d["section_points"][:9]),
                              "section_points has 9 entries"),
    "demo-names-length": (lambda d: d.update(demo_names=d["demo_names"] + ["extra"]),
                          "demo_names has 4 entries"),
    "boundaries-length": (lambda d: d.update(boundaries=d["boundaries"][:7]), "boundaries has 7 entries"),
    "nan-radius": (lambda d: _set(d, "radii", 5, np.nan), "radii has the non-finite value nan"),
    "negative-radius": (lambda d: _set(d, "radii", 5, -1.0), "negative"),
    "nan-directrix": (lambda d: d["directrix"][2].update(x=math.nan), "directrix has the non-finite"),
    "inf-demos": (lambda d: _set(d, "demos", 11, np.inf), "demos has the non-finite value inf"),
    "nan-plane-normal": (lambda d: d["plane_normal"].update(z=math.nan), "plane_normal"),
    "zero-plane-normal": (lambda d: d.update(plane_normal={"x": 0.0, "y": 0.0, "z": 0.0}), "plane_normal has norm"),
    "params-not-json": (lambda d: d.update(params_json="{n_angles: 16"), "params_json is not valid JSON"),
    "params-not-object": (lambda d: d.update(params_json="[1, 2]"), "params_json holds a list"),
    "params-unknown-key": (lambda d: d.update(params_json='{"bogus": 1}'), "unknown key(s) bogus"),
    "params-bad-value": (lambda d: d.update(params_json='{"n_angles": 2}'), "n_angles must be"),
    "params-bad-size": (lambda d: d.update(params_json='{"object_size": [0.3, "x", 1]}'), "object_size"),
}


@pytest.mark.parametrize("case", sorted(GC_CASES))
def test_gc_message_is_checked_where_it_is_decoded(tmp_path, case):
    from cbtools.lfd.gc.logio import read_gc

    mutate, needle = GC_CASES[case]
    path = gc_log(tmp_path / "gc.mcap", mutate)
    with pytest.raises(BadInput) as e:
        read_gc(path)
    text = str(e.value)
    assert text.startswith(f"{path}: topic '/gc/cylinder': ") and needle in text, text
    assert "\n" not in text


@pytest.mark.parametrize("case", ["zero-norm-frame", "too-few-radii", "critical-index-out-of-range",
                                  "params-not-json"])
def test_reproduce_refuses_a_bad_gc(tmp_path, case):
    mutate, needle = GC_CASES[case]
    path = gc_log(tmp_path / "gc.mcap", mutate)
    out = tmp_path / "traj.mcap"
    clean_failure(run_cli("reproduce", path, "-o", out), str(path), "/gc/cylinder", needle, out=out)


def test_refine_refuses_a_bad_gc(tmp_path):
    """refine reads /trajectory/gc through the same decoder."""
    with LogReader(TRAJ_LOG) as r:
        msgs = [(m.topic, m.schema, m.msg.to_dict(), m.log_time_ns) for m in r.messages()]
    path = tmp_path / "traj.mcap"
    with LogWriter(path) as w:
        for topic, schema, d, t in msgs:
            if topic == "/trajectory/gc":
                d["radii"] = d["radii"][:-3]
            w.write(topic, schema, d, log_time_ns=t)
    out = tmp_path / "refined.mcap"
    clean_failure(run_cli("refine", path, "--cell", "2,0", "-o", out), str(path), "/trajectory/gc", "radii",
                  out=out)


def test_non_unit_gc_quaternions_are_normalised(tmp_path):
    from cbtools.lfd.gc.logio import read_gc

    def scale(d):
        for key in ("frames", "mean_orientations", "critical_orientations"):
            d[key] = [{k: 3.0 * v for k, v in q.items()} for q in d[key]]

    a, _ = read_gc(GC_LOG)
    b, _ = read_gc(gc_log(tmp_path / "gc.mcap", scale))
    assert np.allclose(a.frames, b.frames, atol=1e-12)
    assert np.allclose(a.mean_orientations, b.mean_orientations, atol=1e-12)
    assert np.allclose(np.linalg.norm(b.critical_orientations, axis=1), 1.0)


# ------------------------------------------------------------------------------ 3 ik quaternions
def _traj(n=12):
    from cbtools.lfd.demos.logio import POSE_COLS
    from cbtools.log import read_frame

    df = read_frame(FIXTURES / "ik" / "input.mcap", "/trajectory/ee_pose")
    return df.select(POSE_COLS).to_numpy()[:n].copy()


@pytest.mark.parametrize("case", ["zero", "nan"])
def test_ik_refuses_bad_quaternions(tmp_path, case):
    rows = _traj()
    if case == "zero":
        rows[4, 3:] = 0.0
        needles = ["orientation of waypoint 4 (log_time 80000000 ns) has norm 0"]
    else:
        rows[4, 5] = np.nan
        needles = ["orientation.z of waypoint 4 (log_time 80000000 ns) is nan"]
    src = poses_log(tmp_path / "traj.mcap", {"/trajectory/ee_pose": rows})
    out = tmp_path / "joints.mcap"
    clean_failure(run_cli("ik", src, "-o", out), str(src), "/trajectory/ee_pose", *needles, out=out)


def test_ik_normalises_non_unit_quaternions(tmp_path):
    from cbtools.log import read_frame

    rows = _traj()
    scaled = rows.copy()
    scaled[:, 3:] *= np.linspace(0.5, 3.0, len(rows))[:, None]
    a = poses_log(tmp_path / "unit.mcap", {"/trajectory/ee_pose": rows})
    b = poses_log(tmp_path / "scaled.mcap", {"/trajectory/ee_pose": scaled})
    run_stage("ik", [a], tmp_path / "a.mcap", {})
    run_stage("ik", [b], tmp_path / "b.mcap", {})
    qa = np.array(read_frame(tmp_path / "a.mcap", "/trajectory/joint_states")["position"].to_list())
    qb = np.array(read_frame(tmp_path / "b.mcap", "/trajectory/joint_states")["position"].to_list())
    assert np.allclose(qa, qb, atol=1e-9)


@pytest.mark.parametrize("flag,value,needle", [("--pos-tol-mm", "-1", "pos_tol_mm must be"),
                                               ("--pos-tol-mm", "0", "pos_tol_mm must be"),
                                               ("--rot-tol-deg", "-0.1", "rot_tol_deg must be"),
                                               ("--velocity-scale", "1.5", "velocity_scale must be")])
def test_ik_flags(tmp_path, flag, value, needle):
    out = tmp_path / "joints.mcap"
    clean_failure(run_cli("ik", FIXTURES / "ik" / "input.mcap", "-o", out, flag, value), needle, out=out)


# ------------------------------------------------------------------------------ 4 every config field
CONFIG_CASES = [
    ("align", {"epsilon": -0.1}, "epsilon must be"),
    ("align", {"n": 1}, "n must be"),
    ("align", {"n": 10**9}, "MAX_POINTS"),
    ("align", {"rot_scale": -1.0}, "rot_scale must be"),
    ("align", {"window": 1.5}, "window must be"),
    ("align", {"smooth": -3}, "smooth must be"),
    ("align", {"topic": ""}, "topic must be"),
    ("gc", {"n_angles": 4}, "n_angles must be"),
    ("gc", {"n_angles": 10**7}, "n_angles must be"),
    ("gc", {"section_window": -1}, "section_window must be"),
    ("gc", {"orientation_window": -1}, "orientation_window must be"),
    ("gc", {"object_size": [0.3, -0.3, 0.01]}, "object_size must be"),
    ("gc", {"plane_axis": [0.0, 0.0, 0.0]}, "plane_axis must be"),
    ("gc", {"curve_samples": 2}, "curve_samples must be"),
    ("gc", {"tangent_length": -0.05}, "tangent_length must be"),
    ("reproduce", {"eta_outside": 1.5}, "eta_outside must be"),
    ("reproduce", {"coplanar_tol": -0.01}, "coplanar_tol must be"),
    ("reproduce", {"method": "gcx"}, "method must be"),
    ("reproduce", {"start": "nan,0,1"}, "start"),
    ("refine", {"cell": "99,99"}, "outside the grid"),
    ("refine", {"cell": "2,0", "epsilon": -1.0}, "epsilon must be"),
    ("refine", {"cell": "2,0", "margin": -0.1}, "margin must be"),
    ("collect-demos", {"per_target": 0}, "per_target must be"),
    ("collect-demos", {"per_target": 10**6}, "MAX_DEMOS"),
    ("collect-demos", {"targets": "2,0;99,0"}, "outside the grid"),
    ("collect-demos", {"pos_noise_mm": -1.0}, "pos_noise_mm must be"),
    ("collect-demos", {"rot_noise_deg": 1e6}, "rot_noise_deg must be"),
    ("collect-demos", {"samples_min": 1}, "samples_min must be"),
    ("collect-demos", {"samples_max": 10**9}, "samples_max must be"),
    ("collect-demos", {"samples_max": 1000}, "samples_max must be"),
    ("collect-demos", {"per_target": 100, "samples_max": 10_000}, "MAX_COLLECT_SAMPLES"),
    ("collect-demos", {"start": "1e6,0,0"}, "from the robot base"),
    ("collect-demos", {"start": "nan,0,1"}, "finite"),
    ("ik", {"pos_tol_mm": -1.0}, "pos_tol_mm must be"),
    ("ik", {"rot_tol_deg": 0.0}, "rot_tol_deg must be"),
    ("ik", {"velocity_scale": 0.0}, "velocity_scale must be"),
    ("ik", {"frame": "flange"}, "frame must be"),
    ("ik", {"robot": "r2d2"}, "unknown robot"),
    ("evaluate", {"processes": 0}, "processes must be"),
    ("evaluate", {"processes": 10**6}, "MAX_PROCESSES"),
    ("evaluate", {"threshold_cm3": 0.0}, "threshold_cm3 must be"),
    ("evaluate", {"threshold_cm3": 1e9}, "threshold_cm3 must be"),
    ("evaluate", {"min_success": 101.0}, "min_success must be"),
    ("evaluate", {"target": "2,0;2,1"}, "target must be one cell"),
    ("evaluate", {"robot": "r2d2"}, "unknown robot"),
    ("lfd-experiment", {"starts": -1}, "starts must be"),
    ("lfd-experiment", {"starts": 10**6}, "MAX_STARTS"),
    ("lfd-experiment", {"new_starts": 10**6}, "MAX_STARTS"),
    ("lfd-experiment", {"new_targets": 11}, "new_targets must be"),
    ("lfd-experiment", {"n": 1}, "n must be"),
    ("lfd-experiment", {"epsilon": -1.0}, "epsilon must be"),
    ("lfd-experiment", {"threshold_cm3": -5.0}, "threshold_cm3 must be"),
    ("lfd-experiment", {"processes": 0}, "processes must be"),
    ("lfd-experiment", {"min_success": 200.0}, "min_success must be"),
    ("lfd-experiment", {"save_paths": -1}, "save_paths must be"),
]


@pytest.mark.parametrize("stage,params,needle", CONFIG_CASES,
                         ids=[f"{s}-{next(iter(p))}-{i}" for i, (s, p, _) in enumerate(CONFIG_CASES)])
def test_config_fields_are_range_checked(stage, params, needle):
    with pytest.raises(BadInput) as e:
        make_config(get_stage(stage), params)
    text = str(e.value)
    assert needle in text and "\n" not in text, text


@pytest.mark.parametrize("cls,kw,needle", [
    ("execution.evaluate.EvalConfig", {"settle_s": 1e9}, "settle_s must be"),
    ("execution.evaluate.EvalConfig", {"max_step": 1e-12}, "max_step must be"),
    ("execution.evaluate.EvalConfig", {"contact_tol": -1.0}, "contact_tol must be"),
    ("execution.ik.IKConfig", {"damping": float("nan")}, "damping must be"),
    ("execution.ik.IKConfig", {"iters": 0}, "iters must be"),
    ("gc.gc.GCParams", {"tangent_window": 0}, "tangent_window must be"),
])
def test_core_configs_are_range_checked(cls, kw, needle):
    import importlib

    mod, _, name = cls.rpartition(".")
    with pytest.raises(ValueError, match=needle):
        getattr(importlib.import_module(f"cbtools.lfd.{mod}"), name)(**kw)


def test_defaults_pass_every_check():
    for stage in ("align", "gc", "reproduce", "collect-demos", "ik", "evaluate", "lfd-experiment"):
        make_config(get_stage(stage), {})
    make_config(get_stage("refine"), {"cell": "2,0"})


# ------------------------------------------------------------------------------ 5 bounded work
@pytest.mark.parametrize("args,needle", [
    (["--start", "1e9,0,1", "--target", "1e9,1e9,1e9"], "outside the bounding box of the GC translated to --target"),
    (["--start", "1e4,0,1"], "outside the bounding box of the GC"),
    (["--target", "1e4,0,1"], "the random start"),
])
def test_reproduce_refuses_a_start_no_robot_reaches(tmp_path, args, needle):
    out = tmp_path / "traj.mcap"
    line = clean_failure(run_cli("reproduce", GC_LOG, "-o", out, *args), str(GC_LOG), needle, out=out)
    assert "at most" in line and "MAX_START_FACTOR" in line


def test_reproduce_start_limit_is_capped_by_robot_reach():
    from cbtools.lfd.gc.logio import read_gc
    from cbtools.lfd.reproduce.reproduce import start_limit
    from cbtools.sim.ceiling import max_tile_reach

    gc, _ = read_gc(GC_LOG)
    limit, why = start_limit(gc)
    assert 0 < limit <= 2 * max_tile_reach()[1] and "MAX_START_FACTOR" in why
    big = gc.translated(np.zeros(3))
    big = type(gc)(**{**big.__dict__, "directrix": big.directrix * 1000, "radii": big.radii * 1000})
    limit, why = start_limit(big)
    assert limit == pytest.approx(2 * max_tile_reach()[1]) and "tile reach" in why


def test_reproduce_waypoints_are_bounded(monkeypatch):
    from cbtools.lfd.gc.logio import read_gc
    from cbtools.lfd.reproduce.reproduce import reproduce_detail

    gc, _ = read_gc(GC_LOG)
    p0 = gc.directrix[0] - 0.5 * gc.frames[0][:, 2] + [0.4, 0.0, 0.0]   # off the first plane: case 3
    assert reproduce_detail(gc, p0).case == "vertex"
    monkeypatch.setattr(K, "MAX_WAYPOINTS", gc.n + 5)
    with pytest.raises(ValueError, match="MAX_WAYPOINTS"):
        reproduce_detail(gc, p0)


def test_collect_demos_count_is_bounded(tmp_path):
    out = tmp_path / "demos.mcap"
    clean_failure(run_cli("collect-demos", "-o", out, "--per-target", "1000000"), "MAX_DEMOS", out=out)


def test_experiment_trials_are_bounded_before_any_work():
    from cbtools.lfd.experiment import experiment as X

    demos = [np.array([[0, 0, 1.0, 0, 0, 0, 1], [1.2, 0.6 * iy, 2.2, 0, 0, 0, 1]]) for iy in (-1, 0, 1)]
    cfg = X.ExperimentConfig(starts=1000, new_starts=1000, new_targets=10)
    with pytest.raises(ValueError, match="MAX_TRIALS"):
        X.run_experiment(demos, cfg)


def test_experiment_cli_refuses_nan_demonstrations(tmp_path):
    d = insertion_demos(2, n_raw=(60, 70))
    d[1][5, 0] = np.nan
    src = tmp_path / "demos.mcap"
    write_demos_log(src, d)
    out = tmp_path / "exp.mcap"
    clean_failure(run_cli("lfd-experiment", src, "-o", out), str(src), "/demos/d1/ee_pose",
                  "position.x of pose 5", out=out)


# ------------------------------------------------------------------------------ 6 align inputs
@pytest.mark.parametrize("case", ["nan", "zero-quaternion", "one-pose", "wrong-type", "none"])
def test_align_refuses_bad_demonstrations(tmp_path, case):
    d = [x.copy() for x in insertion_demos(2, n_raw=(80, 90))]
    topics = {"/demos/d0/ee_pose": d[0], "/demos/d1/ee_pose": d[1]}
    schema = POSE_TYPE
    if case == "nan":
        d[1][12, 1] = np.nan
        needles = ["/demos/d1/ee_pose", "position.y of pose 12 is nan"]
    elif case == "zero-quaternion":
        d[0][3, 3:] = 0.0
        needles = ["/demos/d0/ee_pose", "orientation of pose 3 has norm 0"]
    elif case == "one-pose":
        topics["/demos/d1/ee_pose"] = d[1][:1]
        needles = ["/demos/d1/ee_pose", "has 1 poses"]
    elif case == "wrong-type":
        schema = "std_msgs/msg/String"
        needles = ["/demos/d0/ee_pose", "carries std_msgs/msg/String"]
    else:
        topics = {"/demos/d0/ee_pose": d[0]}
        needles = ["need at least 2", "found 1"]
    src = poses_log(tmp_path / "demos.mcap", topics, schema=schema)
    out = tmp_path / "aligned.mcap"
    clean_failure(run_cli("align", src, "-o", out, "--n", "40"), str(src), *needles, out=out)


# ------------------------------------------------------------------------------ refine inputs
def test_refine_refuses_zero_quaternion_waypoints(tmp_path):
    with LogReader(TRAJ_LOG) as r:
        msgs = [(m.topic, m.schema, m.msg.to_dict(), m.log_time_ns) for m in r.messages()]
    path = tmp_path / "traj.mcap"
    k = 0
    with LogWriter(path) as w:
        for topic, schema, d, t in msgs:
            if topic == "/trajectory/ee_pose":
                if k == 6:
                    d["pose"]["orientation"] = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}
                k += 1
            w.write(topic, schema, d, log_time_ns=t)
    out = tmp_path / "refined.mcap"
    clean_failure(run_cli("refine", path, "--cell", "2,0", "-o", out), str(path), "/trajectory/ee_pose",
                  "orientation of waypoint 6", out=out)


@pytest.mark.parametrize("content,needle", [('{"target": [2, 0], "obstacles": [{"lo": [0, 0, 0]}]}', "KeyError"),
                                            ('[{"lo": [0, 0, "x"], "hi": [1, 1, 1]}]', "ValueError"),
                                            ('[{"lo": [0, 0, 1], "hi": [1, 1, 0]}]', "lo > hi"),
                                            ('{"target": [99, 0]}', "outside the grid")])
def test_refine_refuses_a_bad_cell_file(tmp_path, content, needle):
    scene = tmp_path / "scene.json"
    scene.write_text(content)
    out = tmp_path / "refined.mcap"
    clean_failure(run_cli("refine", TRAJ_LOG, "--cell-file", scene, "-o", out), str(scene), needle, out=out)


def test_evaluate_trials_are_bounded(tmp_path, monkeypatch):
    monkeypatch.setattr(K, "MAX_TRIALS", 0)
    out = tmp_path / "trials.mcap"
    with pytest.raises(BadInput, match="MAX_TRIALS = 0"):
        run_stage("evaluate", [JOINTS_LOG], out, {})
    assert not out.exists()


def test_evaluate_refuses_a_trial_too_long_to_check(tmp_path, monkeypatch):
    """The interpolated replay is sized before it is allocated (MAX_REPLAY_POSES)."""
    from cbtools.lfd.execution import evaluate as E
    from cbtools.sim import ceiling as C

    _, q = joints_rows()
    monkeypatch.setattr(K, "MAX_REPLAY_POSES", len(q))
    with pytest.raises(E.TrialTooLong, match="MAX_REPLAY_POSES"):
        E.evaluate_trials([E.Trial("gco", 0, C.site((2, 0)), q, source="x.mcap: topic '/j'")])


@pytest.mark.parametrize("flag,value,needle", [("--processes", "0", "processes must be"),
                                               ("--starts", "1000000", "MAX_STARTS")])
def test_experiment_flags(tmp_path, flag, value, needle):
    out = tmp_path / "exp.mcap"
    clean_failure(run_cli("lfd-experiment", FIXTURES / "align" / "input.mcap", "-o", out, flag, value),
                  needle, out=out)
