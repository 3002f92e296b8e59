"""Twin bridge latency and loss on loopback (targets: MQTT one-way p99 < 2 ms at 250 Hz,
ADS command-to-state p99 < 1 ms at 1 kHz, zero lost messages over 10 minutes).

    .venv/bin/python benchmarks/bench_twin.py                    # 15 s per transport
    .venv/bin/python benchmarks/bench_twin.py --minutes 10 --broker mosquitto
    .venv/bin/python benchmarks/bench_twin.py --broker mqtt://127.0.0.1:1883 --qos1

--broker: '' the embedded amqtt broker, 'mosquitto' a mosquitto started on a free loopback
port, or mqtt://host:port of a running one. Figures are printed, not asserted.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from cbtools.twin import constants as C
from cbtools.twin.analysis import latency_stats
from cbtools.twin.config import TwinRunConfig
from cbtools.twin.kinematics import chain
from cbtools.twin.planner import experiment_plan
from cbtools.twin.runner import run_session
from cbtools.twin.transport import free_port


@contextmanager
def mosquitto():
    exe = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    if not Path(exe).exists():
        raise SystemExit("mosquitto is not installed (apt-get install mosquitto)")
    port = free_port()
    with tempfile.TemporaryDirectory() as d:
        conf = Path(d) / "m.conf"
        conf.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\nset_tcp_nodelay true\n")
        proc = subprocess.Popen([exe, "-c", str(conf)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(0.3)
        try:
            yield f"mqtt://127.0.0.1:{port}"
        finally:
            proc.terminate()
            proc.wait()


def bench(transport: str, seconds: float, broker: str, qos: int, codec: str) -> dict:
    # the bridges' own rates (250 Hz MQTT, 1 kHz ADS), not the reach trajectory's 100 Hz default
    cfg = TwinRunConfig(transport=transport, duration=seconds, broker=broker, qos=qos, codec=codec,
                        rate=250.0 if transport == "mqtt" else 1000.0)
    plan = experiment_plan(chain("kr120"), "reach", 1.0 / cfg.effective_rate)
    t0 = time.perf_counter()
    rec = run_session(cfg, plan)
    wall = time.perf_counter() - t0
    row = {"transport": transport, "rate_hz": cfg.effective_rate, "seconds": round(wall, 1),
           "sent": rec.stats["commands_sent"]}
    for d in (C.DIR_COMMAND, C.DIR_ROUNDTRIP, C.DIR_STATE):
        a = rec.latency.get(d)
        if a is not None and len(a):
            row[d] = latency_stats(a[:, 1], a[:, 2])
    rx = rec.latency[C.DIR_COMMAND][:, 0]
    row["lost"] = rec.stats["commands_sent"] - int(np.unique(rx).size)
    row["malformed"] = rec.stats["malformed_command"] + rec.stats["malformed_state"]
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=0.25, help="run length per transport (default 15 s)")
    p.add_argument("--broker", default="", help="'' embedded, 'mosquitto', or mqtt://host:port")
    p.add_argument("--qos1", action="store_true")
    p.add_argument("--codec", default="fixed", choices=("fixed", "lossless"))
    p.add_argument("--only", choices=("mqtt", "ads"), default=None)
    a = p.parse_args()
    seconds = a.minutes * 60.0
    rows = []
    if a.only in (None, "mqtt"):
        if a.broker == "mosquitto":
            with mosquitto() as url:
                rows.append(bench("mqtt", seconds, url, int(a.qos1), a.codec) | {"broker": "mosquitto"})
        else:
            rows.append(bench("mqtt", seconds, a.broker, int(a.qos1), a.codec) |
                        {"broker": a.broker or "embedded amqtt"})
    if a.only in (None, "ads"):
        rows.append(bench("ads", seconds, "", 0, a.codec) | {"broker": "AdsTestServer"})
    print(f"\nbench_twin: {a.minutes:g} min per transport, QoS {int(a.qos1)}, codec {a.codec}")
    hdr = (f"{'transport':9s} {'server':16s} {'Hz':>6s} {'metric':22s} {'n':>7s} "
           f"{'p50':>7s} {'p99':>7s} {'max':>8s} {'lost':>5s} {'bad':>4s}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        for d, label in ((C.DIR_COMMAND, "one-way command (ms)"), (C.DIR_ROUNDTRIP, "command-to-state (ms)"),
                         (C.DIR_STATE, "one-way state (ms)")):
            s = r.get(d)
            if not s:
                continue
            print(f"{r['transport']:9s} {r['broker'][:16]:16s} {r['rate_hz']:>6.0f} {label:22s} {s['count']:>7d} "
                  f"{s['p50']:>7.3f} {s['p99']:>7.3f} {s['max']:>8.3f} {r['lost']:>5d} {r['malformed']:>4d}")


if __name__ == "__main__":
    main()
