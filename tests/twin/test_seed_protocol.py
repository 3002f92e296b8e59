"""The seed's protocol (section 4.5): trajectory runs, rates, the fault-injected PCA run."""
import numpy as np
import pytest

from cbtools.twin import constants as C
from cbtools.twin.config import TwinRunConfig
from cbtools.twin.logio import trajectory_runs
from cbtools.twin.runner import run_session


def test_trajectory_runs_split_passes_and_segments_and_mark_cut_runs():
    segments = [("x", 0, 3), ("y", 3, 5)]
    # pass 0 commands plan indices 1..4 (x: 1, 2; y: 3, 4), pass 1 indices 1..3 (cut short in y)
    index = [1, 2, 3, 4, 1, 2, 3]
    passes = [0, 0, 0, 0, 1, 1, 1]
    seqs = list(range(7))
    runs = trajectory_runs(index, passes, seqs, segments)
    assert [(r["trajectory"], r["pass"], r["first_seq"], r["last_seq"], r["complete"]) for r in runs] == [
        ("x", 0, 0, 1, True), ("y", 0, 2, 3, True), ("x", 1, 4, 5, True), ("y", 1, 6, 6, False)]


def test_default_rates_follow_the_seed():
    assert TwinRunConfig(trajectory="reach").effective_rate == 100.0          # MATLAB: up to 100 Hz
    assert TwinRunConfig(trajectory="reach", transport="ads").effective_rate == 100.0
    assert TwinRunConfig(trajectory="x").effective_rate == 250.0              # MQTT bridge
    assert TwinRunConfig(trajectory="x", transport="ads").effective_rate == 1000.0
    assert TwinRunConfig(trajectory="reach", rate=250.0).effective_rate == 250.0
    with pytest.raises(ValueError, match="peer physical"):
        TwinRunConfig(fault="drop", peer="virtual")


def _ramp(rate=250.0, seconds=2.0, to=0.6):
    from cbtools.twin.kinematics import chain

    ch = chain("kr120")
    n = int(seconds * rate)
    plan = np.tile(ch.home, (n, 1))
    plan[:, 0] += np.linspace(0.0, to, n)
    return plan


def test_repeat_plays_the_plan_n_times_and_the_robot_record_is_dense():
    rate = 250.0
    plan = _ramp(rate, seconds=0.4, to=0.05)
    rec = run_session(TwinRunConfig(transport="ads", rate=rate, repeat=3), plan)
    assert rec.stats["commands_sent"] == 3 * (len(plan) - 1)
    assert np.unique(rec.command_pass).tolist() == [0, 1, 2]
    runs = trajectory_runs(rec.command_index, rec.command_pass, rec.command_seq, rec.segments)
    assert len(runs) == 3 and all(r["complete"] for r in runs)
    # the robot's own record, every 1 ms PLC cycle: far denser than the 250 Hz commands
    assert len(rec.measured_t) > 3 * len(rec.command_t)


def test_pca_fires_under_dropped_frames_and_bounds_the_discrepancy():
    """A physical robot that loses every command frame for 0.8 s while the plan moves A1 at
    0.3 rad/s: with Algorithm 5 the virtual robot holds once the difference passes 0.1 rad;
    without it the difference grows to the whole outage's motion."""
    rate = 250.0
    plan = _ramp(rate)
    out = {}
    for pca in (True, False):
        cfg = TwinRunConfig(transport="ads", rate=rate, duration=0, fault="drop", fault_start_s=0.5,
                            fault_duration_s=0.8, pca=pca)
        rec = run_session(cfg, plan)
        t = rec.physical_t
        qv = np.stack([np.interp(t, rec.virtual_t, rec.virtual_q[:, j]) for j in range(7)], axis=1)
        out[pca] = (rec, float(np.max(np.abs(qv - rec.physical_q)[:, 0])))
        rx = np.unique(rec.latency[C.DIR_COMMAND][:, 0]).size
        assert rec.stats["commands_sent"] - rx > 0.5 * rate      # frames were lost
    on, off = out[True], out[False]
    assert on[0].stats["pca_triggers"] > 0 and off[0].stats["pca_triggers"] == 0
    assert any(e.event == C.EV_REPLAN for e in on[0].pca_events)
    assert on[1] < 0.13 and off[1] > 0.18
    # with the PCA every waypoint is still commanded: the run ends at the plan's end
    assert on[0].command_q[-1][0] == pytest.approx(plan[-1][0])


def test_bad_protocol_flags_are_one_sentence_exit_2(cli, tmp_path):
    out = tmp_path / "x.mcap"
    r = cli("twin", "run", "-o", out, "--trajectory", "cartesian", "--repeat", "10000")
    assert r.returncode == 2 and "--repeat" in r.stderr and "Traceback" not in r.stderr
    r = cli("twin", "run", "-o", out, "--fault", "drop", "--peer", "virtual")
    assert r.returncode == 2 and "peer physical" in r.stderr
    r = cli("twin", "run", "-o", out, "--joint-resolution", "0.01rad")
    assert r.returncode == 2 and "joint_resolution" in r.stderr.replace("-", "_")
    r = cli("twin", "analyze", out, "--reach-tol-rad", "0")
    assert r.returncode == 2 and "reach_tol_rad" in r.stderr.replace("-", "_")
    assert not out.exists()
