"""The embedded broker (amqtt) on a loaded machine: flow control keeps every command.

amqtt is pure Python in one process; with busy processes beside it, it delivers fewer frames
a second than the twin sends and, without back-pressure, queues them without bound: the run
ended with the last few thousand commands still queued, counted lost (issue 23). Here two
busy loops share the CPU for the whole run, at 1 kHz (four times the seed's MQTT rate, more
than amqtt carries even on a quiet core) and 4,800 commands (more than the 2 s window, so
the bridge has to wait), and not one command may be lost. Without flow control this run
lost ~80% of its commands on a loaded 2-core machine."""
import subprocess
import sys

import numpy as np
import pytest

from cbtools.twin import constants as C
from cbtools.twin.config import TwinRunConfig
from cbtools.twin.kinematics import chain
from cbtools.twin.planner import experiment_segments, segment_bounds
from cbtools.twin.runner import run_session

HOG = "while True: pass"


@pytest.fixture
def cpu_hogs():
    """Two busy-loop processes for the duration of the test, killed whatever happens."""
    procs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(2)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(10)


@pytest.mark.timeout(600)  # ~45 s at load 8 on 2 cores (the loop slows to what the broker carries)
def test_embedded_broker_loses_no_command_beside_cpu_hogs(cpu_hogs, monkeypatch):
    monkeypatch.delenv(C.ENV_BROKER, raising=False)   # the embedded broker, on 127.0.0.1
    cfg = TwinRunConfig(transport="mqtt", trajectory="x", cartesian_speed=0.5, repeat=4, rate=1000.0,
                        pca=False, broker="")
    parts = experiment_segments(chain(cfg.robot), cfg.trajectory, 1.0 / cfg.effective_rate, seed=0,
                                n_goals=cfg.n_goals, cartesian_speed_m_s=cfg.cartesian_speed)
    plan = np.concatenate([p for _, p in parts])
    assert all(p.poll() is None for p in cpu_hogs)
    rec = run_session(cfg, plan, segments=segment_bounds(parts))
    assert all(p.poll() is None for p in cpu_hogs)     # they ran beside the whole session
    s = rec.stats
    assert s["commands_sent"] >= 4 * (len(plan) - 1) and s["commands_not_accepted"] == 0
    got = np.unique(rec.latency[C.DIR_COMMAND][:, 0])
    lost = np.setdiff1d(rec.command_seq, got)
    assert lost.size == 0, (f"{lost.size} of {s['commands_sent']} commands lost (seq {lost[0]}..{lost[-1]}); "
                            f"flow control waited {s['flow_control_wait_s']:.1f} s")
    assert s["reconnects_virtual"] == 0 and s["reconnects_physical"] == 0
    assert s["states_received"] > 0 and s["malformed_state"] == 0
    print(f"{s['commands_sent']} commands, flow control waited {s['flow_control_wait_s']:.1f} s, "
          f"{s['states_skipped']} state samples skipped")
