"""Write and read N sensor_msgs/JointState messages (6 joints): cbtools vs plain mcap_ros2.

    .venv/bin/python benchmarks/bench_log.py [--n 100000] [--repeat 3]

Baselines, run in the same process on the same messages:
* write:      mcap_ros2.writer.Writer.write_message (same chunk size and zstd compression)
* iterate:    mcap_ros2.reader.read_ros2_messages, touching one field per message
* read_frame: the same read_ros2_messages loop collecting every field into columns and
              building the polars DataFrame (what an analysis stage would otherwise write)
Prints messages/s for each and the ratio cbtools / baseline (best of --repeat runs).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import polars as pl
from mcap_ros2.reader import read_ros2_messages
from mcap_ros2.writer import Writer as Ros2Writer

from cbtools.log import LogReader, LogWriter, default_registry, read_frame, stamp

TYPE = "sensor_msgs/msg/JointState"
NAMES = [f"A{i}" for i in range(1, 7)]


def messages(n: int) -> list[dict]:
    rng = np.random.default_rng(0)
    q = rng.normal(size=(n, 6)).tolist()
    dq = rng.normal(size=(n, 6)).tolist()
    return [{"header": {"stamp": stamp(i * 1_000_000), "frame_id": "base"}, "name": NAMES,
             "position": q[i], "velocity": dq[i], "effort": []} for i in range(n)]


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n, msgs = args.n, messages(args.n)
    tmp = Path(tempfile.mkdtemp(prefix="bench_log_"))
    ours_path, ref_path = tmp / "ours.mcap", tmp / "ref.mcap"
    text = default_registry().definition_text(TYPE)

    def write_ours():
        with LogWriter(ours_path, force=True) as w:
            for i, m in enumerate(msgs):
                w.write("/joint_states", TYPE, m, i * 1_000_000)

    def write_ref():
        with open(ref_path, "wb") as f:
            w = Ros2Writer(f)
            schema = w.register_msgdef(TYPE, text)
            for i, m in enumerate(msgs):
                w.write_message("/joint_states", schema, m, log_time=i * 1_000_000,
                                publish_time=i * 1_000_000)
            w.finish()

    def iterate_ours():
        with LogReader(ref_path) as r:
            total = 0.0
            for m in r.messages("/joint_states"):
                total += m.msg.position[0]

    def iterate_ref():
        total = 0.0
        for m in read_ros2_messages(str(ref_path), topics=["/joint_states"]):
            total += m.ros_msg.position[0]

    def frame_ours():
        df = read_frame(ref_path, "/joint_states")
        assert df.height == n

    def frame_ref():
        cols: dict[str, list] = {k: [] for k in (
            "log_time", "header_stamp_sec", "header_stamp_nanosec", "header_frame_id", "name",
            "position", "velocity", "effort")}
        for m in read_ros2_messages(str(ref_path), topics=["/joint_states"]):
            msg = m.ros_msg
            cols["log_time"].append(m.log_time_ns)
            cols["header_stamp_sec"].append(msg.header.stamp.sec)
            cols["header_stamp_nanosec"].append(msg.header.stamp.nanosec)
            cols["header_frame_id"].append(msg.header.frame_id)
            cols["name"].append(msg.name)
            cols["position"].append(msg.position)
            cols["velocity"].append(msg.velocity)
            cols["effort"].append(msg.effort)
        df = pl.DataFrame(cols)
        assert df.height == n

    write_ref()  # the readers below read the baseline's own file
    rows = []
    for label, ours, ref in (("write", write_ours, write_ref),
                             ("iterate", iterate_ours, iterate_ref),
                             ("read_frame", frame_ours, frame_ref)):
        t_ref = best(ref, args.repeat)
        t_ours = best(ours, args.repeat)
        rows.append((label, n / t_ours, n / t_ref, t_ref / t_ours))
    print(f"{n} sensor_msgs/JointState messages (6 joints), best of {args.repeat}")
    print(f"{'operation':12s} {'cbtools msg/s':>14s} {'mcap_ros2 msg/s':>16s} {'ratio':>7s}")
    for label, ours, ref, ratio in rows:
        print(f"{label:12s} {ours:14,.0f} {ref:16,.0f} {ratio:6.2f}x")
    same = read_frame(ours_path, "/joint_states").drop("log_time").equals(
        read_frame(ref_path, "/joint_states").drop("log_time"))
    print(f"cbtools and mcap_ros2 files decode to the same frame: {same}")


if __name__ == "__main__":
    main()
