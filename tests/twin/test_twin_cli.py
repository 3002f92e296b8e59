"""twin run / twin analyze as a user runs them, and the faults that need a whole session."""
import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np

from cbtools.log import LogReader, LogWriter, stamp
from cbtools.twin import constants as C
from cbtools.twin.config import TwinRunConfig
from cbtools.twin.kinematics import chain
from cbtools.twin.planner import experiment_plan
from cbtools.twin.runner import run_session


def test_run_then_analyze_json(cli, tmp_path):
    out = tmp_path / "run.mcap"
    r = cli("twin", "run", "-o", out, "--duration", "1.5", "--rate", "100", "--trajectory", "random",
            "--n-goals", "2", "--codec", "lossless", "-q")
    assert r.returncode == 0, r.stderr
    with LogReader(out) as rd:
        counts = {c.topic: c.count for c in rd.channels()}
        assert rd.provenance()["params"]["trajectory"] == "random"
    for t in (C.TOPIC_VIRTUAL, C.TOPIC_PHYSICAL, C.TOPIC_COMMAND, C.TOPIC_TF, C.TOPIC_LATENCY, C.TOPIC_STATS):
        assert counts.get(t, 0) > 0, t
    assert counts[C.TOPIC_VIRTUAL] == 150
    a = cli("twin", "analyze", out, "--json")
    assert a.returncode == 0, a.stderr
    res = json.loads(a.stdout)
    assert set(res) >= {"joints", "ee_mm", "lag_ms", "latency_ms", "messages", "transmission_ms"}
    assert set(res["joints"]) == set(C.FRAME_JOINTS)
    assert {"p50", "p99", "max"} <= set(res["latency_ms"]["command"])
    assert res["messages"]["command"]["lost"] == 0 and res["messages"]["malformed"] == 0
    # the seed's definition by default: no lag removed, but the lag is estimated and reported
    assert res["lag_compensated"] is False and "compensated" not in res
    assert 0 < res["lag_ms"] < 200                     # PT1 filter (20 ms) + transport
    assert res["joints"]["A1"]["avg"] < 0.05
    assert res["transmission_ms"]["runs"] >= 1 and res["transmission_ms"]["avg"] > 0
    comp = json.loads(cli("twin", "analyze", out, "--json", "--lag-compensation").stdout)
    assert comp["lag_compensated"] is True and comp["joints"] == res["joints"]
    assert comp["compensated"]["joints"]["A1"]["avg"] < res["joints"]["A1"]["avg"]
    raw = json.loads(cli("twin", "analyze", out, "--json", "--no-lag-compensation").stdout)
    assert raw["lag_compensated"] is False and raw["joints"] == res["joints"]
    assert "Variant (not the seed's)" in cli("twin", "analyze", out, "--lag-compensation").stdout
    text = cli("twin", "analyze", out).stdout
    assert "Average Error" in text and "latency (ms)" in text
    # the views: joint plots for both arms, stick arms in 3D, latency over time
    rrd = tmp_path / "run.rrd"
    v = cli("view", out, "--save", rrd)
    assert v.returncode == 0, v.stderr
    rerun = Path(sys.executable).parent / "rerun"
    printed = subprocess.run([str(rerun), "rrd", "print", str(rrd)], capture_output=True, text=True,
                             timeout=120).stdout
    for entity in ("/twin/joints/A1/virtual", "/twin/joints/E1/physical", "/twin/arms/virtual",
                   "/twin/arms/physical", "/twin/latency/command_ms", "/twin/stats/summary"):
        assert f" - {entity} " in printed, entity
    assert "ViewBlueprint" in printed                      # the twin-run blueprint was sent


def test_unreachable_broker_exits_2_naming_it(cli, tmp_path):
    # a port held bound but not listening: refused for the whole test, and no other process
    # (another test run's broker) can take it meanwhile
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as held:
        held.bind(("127.0.0.1", 0))
        port = held.getsockname()[1]
        r = cli("twin", "run", "-o", tmp_path / "x.mcap", "--broker", f"mqtt://127.0.0.1:{port}")
    assert r.returncode == 2
    assert f"127.0.0.1:{port}" in r.stderr and "Traceback" not in r.stderr
    assert not list(tmp_path.iterdir())


def test_unreachable_plc_exits_2_naming_it(cli, tmp_path):
    r = cli("twin", "run", "-o", tmp_path / "x.mcap", "--transport", "ads", "--peer", "none",
            "--ads-ip", "127.0.0.78")
    assert r.returncode == 2
    assert "127.0.0.78:48898" in r.stderr and "Traceback" not in r.stderr


def test_analyze_names_missing_topic(cli, tmp_path):
    p = tmp_path / "other.mcap"
    with LogWriter(p) as w:
        w.write("/x", "std_msgs/msg/String", {"data": "hi"}, 0)
    r = cli("twin", "analyze", p)
    assert r.returncode == 2 and C.TOPIC_VIRTUAL in r.stderr


def test_run_over_ads_tracks_and_loses_nothing(tmp_path):
    rate = 500.0
    cfg = TwinRunConfig(transport="ads", rate=rate, duration=1.5)
    rec = run_session(cfg, experiment_plan(chain("kr120"), "reach", 1 / rate))
    rx = rec.latency[C.DIR_COMMAND][:, 0]
    assert np.unique(rx).size == rec.stats["commands_sent"] == 750
    assert len(rec.latency[C.DIR_ROUNDTRIP]) > 700
    # the physical robot follows: PT1 (20 ms) lag at these speeds stays well under the threshold
    assert rec.stats["pca_triggers"] == 0


def test_silent_physical_side_holds_the_plan_and_is_recorded():
    rate = 100.0
    cfg = TwinRunConfig(rate=rate, duration=2.5, silence_s=0.15)
    plan = experiment_plan(chain("kr120"), "reach", 1 / rate)

    def pause(tick, runner):
        if tick == 60:
            os.kill(runner.peer_proc.pid, signal.SIGSTOP)
        elif tick == 160:
            os.kill(runner.peer_proc.pid, signal.SIGCONT)

    rec = run_session(cfg, plan, on_tick=pause)
    ev = [e for e in rec.pca_events if e.event in (C.EV_SILENCE, C.EV_SILENCE_END)]
    assert [e.event for e in ev][:2] == [C.EV_SILENCE, C.EV_SILENCE_END]
    assert ev[1].duration_ns > 0.5e9
    # while silent the virtual robot held one pose
    t = (rec.virtual_t - ev[0].t_ns) * 1e-9
    held = rec.virtual_q[(t > 0.05) & (t < 0.5)]
    assert len(held) > 10 and np.ptp(held, axis=0).max() == 0


def test_commands_outside_joint_limits_are_refused_before_sending(cli, tmp_path):
    ch = chain("kr120")
    traj = tmp_path / "traj.mcap"
    with LogWriter(traj) as w:
        for k in range(60):
            q = ch.home.copy()
            q[0] = 0.01 * k
            if 20 <= k < 30:
                q[1] = 0.3                              # A2 limit is -5 deg
            t = k * 10_000_000
            w.write("/joints", "sensor_msgs/msg/JointState",
                    {"header": {"stamp": stamp(t)}, "name": list(C.FRAME_JOINTS), "position": q}, t)
    out = tmp_path / "run.mcap"
    r = cli("twin", "run", "-o", out, "--trajectory", traj, "--duration", "0", "--rate", "100", "-q",
            "--pca-threshold", "1.0")
    assert r.returncode == 0, r.stderr
    with LogReader(out) as rd:
        faults = [m.msg.data for m in rd.messages([C.TOPIC_FAULTS])]
        sent = [m.msg.position for m in rd.messages([C.TOPIC_COMMAND])]
        stats = next(iter(rd.messages([C.TOPIC_STATS]))).msg
    refused = [f for f in faults if "refused before sending" in f]
    assert len(refused) >= 9 and "A2" in refused[0]
    assert all(p[1] <= ch.upper[1] for p in sent)
    assert stats.refused_command == 0                  # nothing bad reached the robot
