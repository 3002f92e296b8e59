"""read_frame: the templated fast path against the message-by-message path."""

import numpy as np
import polars as pl
import pytest

from cbtools.log import LogReader, LogWriter, read_frame, stamp
from cbtools.log.frame import _column_types, _general_frame
from cbtools.log.schema import default_registry


def _general(path, topic, schema):
    with LogReader(path) as r:
        return _general_frame(r, topic, _column_types(default_registry(), schema))


def _joint_log(path, ragged=False, n=300):
    rng = np.random.default_rng(0)
    with LogWriter(path, chunk_size=4096) as w:
        for i in range(n):
            k = 6 if not ragged else 3 + i % 4
            w.write("/js", "sensor_msgs/msg/JointState",
                    {"header": {"stamp": stamp(i), "frame_id": "base" if i % 7 else "odom"},
                     "name": [f"j{j}" for j in range(k)], "position": rng.normal(size=k),
                     "velocity": [], "effort": rng.normal(size=k)}, (n - i) * 1000)


@pytest.mark.parametrize("ragged", [False, True])
def test_fast_and_general_paths_agree(tmp_path, ragged):
    path = tmp_path / "js.mcap"
    _joint_log(path, ragged)
    fast = read_frame(path, "/js")
    assert fast.columns == ["log_time", "header_stamp_sec", "header_stamp_nanosec",
                            "header_frame_id", "name", "position", "velocity", "effort"]
    assert fast["log_time"].is_sorted()
    assert fast.equals(_general(path, "/js", "sensor_msgs/msg/JointState"))
    assert fast.schema["position"] == pl.List(pl.Float64)
    assert fast["header_frame_id"].to_list()[-1] == "odom"  # i = 0 is last in log time


def test_fixed_arrays_and_nested_scalars(tmp_path):
    path = tmp_path / "imu.mcap"
    with LogWriter(path) as w:
        for i in range(50):
            w.write("/imu", "sensor_msgs/msg/Imu",
                    {"header": {"stamp": stamp(i), "frame_id": "imu"},
                     "orientation": {"w": 1.0}, "orientation_covariance": [i] * 9,
                     "angular_velocity": {"z": 0.1 * i}, "angular_velocity_covariance": [0.0] * 9,
                     "linear_acceleration": {"z": 9.81},
                     "linear_acceleration_covariance": [0.0] * 9}, i)
    df = read_frame(path, "/imu")
    assert df["angular_velocity_z"].to_numpy() == pytest.approx(0.1 * np.arange(50))
    assert df["orientation_covariance"][3].to_list() == [3.0] * 9
    assert df.equals(_general(path, "/imu", "sensor_msgs/msg/Imu"))


def test_message_arrays_become_lists_of_structs(tmp_path):
    path = tmp_path / "tf.mcap"
    with LogWriter(path) as w:
        w.write("/tf", "tf2_msgs/msg/TFMessage", {"transforms": [
            {"child_frame_id": "a", "transform": {"translation": {"x": 1.0}}}]}, 5)
    df = read_frame(path, "/tf")
    assert df["transforms"][0][0]["child_frame_id"] == "a"
