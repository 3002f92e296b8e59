"""Writer/reader round trips, atomic output, provenance, attachments, topic selection."""

import pytest

from cbtools.errors import BadInput
from cbtools.log import LogReader, LogWriter, Provenance, stamp, to_ns


def _pose(i):
    return {"header": {"stamp": stamp(i * 10), "frame_id": "world"},
            "pose": {"position": {"x": float(i), "y": 0.0, "z": 0.0},
                     "orientation": {"w": 1.0}}}


def test_round_trip_provenance_attachments(tmp_path):
    path = tmp_path / "a.mcap"
    prov = Provenance(stage="unit", params={"k": 1}, inputs=[{"path": "x", "sha256": "00"}], seed=3)
    with LogWriter(path, provenance=prov) as w:
        for i in range(5):
            w.write("/p", "geometry_msgs/msg/PoseStamped", _pose(i), i * 10)
            w.write("/tf", "tf2_msgs/msg/TFMessage", {"transforms": []}, i * 10)
            w.write("/tf_static", "tf2_msgs/msg/TFMessage", {"transforms": []}, i * 10)
        w.attach("w.pt", b"\x00\x01", "application/x-pytorch")
    with LogReader(path) as r:
        assert [(c.topic, c.count) for c in r.channels()] == [("/p", 5), ("/tf", 5), ("/tf_static", 5)]
        assert r.topics("/tf") == ["/tf"]  # anchored: not /tf_static
        assert r.topics("/tf*") == ["/tf", "/tf_static"]
        msgs = list(r.messages("/p", start_ns=10, end_ns=30))
        assert [m.log_time_ns for m in msgs] == [10, 20, 30]
        assert msgs[0].msg.pose.position.x == 1.0
        assert to_ns(msgs[2].msg.header.stamp) == 30
        p = r.provenance()
        assert p["stage"] == "unit" and p["params"] == {"k": 1} and p["seed"] == "3"
        assert p["inputs"] == [{"path": "x", "sha256": "00"}] and p["end_time"].endswith("Z")
        assert r.attachment("w.pt").data == b"\x00\x01"
        assert r.time_span() == (0, 40)


def test_exception_inside_writer_leaves_nothing(tmp_path):
    path = tmp_path / "b.mcap"
    with pytest.raises(RuntimeError), LogWriter(path) as w:
        w.write("/p", "geometry_msgs/msg/PoseStamped", _pose(0), 0)
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_existing_output_needs_force_and_survives_until_success(tmp_path):
    path = tmp_path / "c.mcap"
    path.write_bytes(b"user data")
    with pytest.raises(BadInput, match="--force"):
        LogWriter(path)
    with pytest.raises(ValueError), LogWriter(path, force=True) as w:
        raise ValueError
    assert path.read_bytes() == b"user data"
    with LogWriter(path, force=True) as w:
        w.write("/s", "std_msgs/msg/String", {"data": "x"}, 0)
    with LogReader(path) as r:
        assert r.topics() == ["/s"]


def test_require_names_the_topics_and_types(tmp_path):
    path = tmp_path / "d.mcap"
    with LogWriter(path) as w:
        w.write("/s", "std_msgs/msg/String", {"data": "x"}, 0)
    with LogReader(path) as r:
        with pytest.raises(BadInput, match=r"topic '/nope' is not in the log; it has: /s"):
            r.require("/nope")
        with pytest.raises(BadInput, match="carries std_msgs/msg/String, expected "
                                           "sensor_msgs/msg/JointState"):
            r.require("/s", "sensor_msgs/JointState")
        with pytest.raises(BadInput, match="not in the log"):
            list(r.messages(["/s", "/missing"]))


def test_one_topic_one_type(tmp_path):
    with LogWriter(tmp_path / "e.mcap") as w:
        w.write("/s", "std_msgs/msg/String", {"data": "x"}, 0)
        with pytest.raises(BadInput, match="already carries"):
            w.write("/s", "geometry_msgs/msg/PoseStamped", _pose(0), 0)


@pytest.mark.parametrize("content,expected", [
    (b"", "file is empty"),
    (b"hello world, not an mcap" * 10, "not an MCAP file"),
])
def test_bad_files(tmp_path, content, expected):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(BadInput, match=expected):
        LogReader(path)


def test_truncated_file(tmp_path):
    path = tmp_path / "t.mcap"
    with LogWriter(path) as w:
        for i in range(2000):
            w.write("/p", "geometry_msgs/msg/PoseStamped", _pose(i), i)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(BadInput, match="cut off"):
        LogReader(path)


def test_raw_copies_of_one_type_with_two_definitions_are_refused(tmp_path):
    import pytest

    from cbtools.errors import BadInput
    from cbtools.log import LogWriter

    with pytest.raises(BadInput, match="differs from the one already"), LogWriter(tmp_path / "x.mcap") as w:
        w.raw_channel("/a", "pkg/msg/T", "int32 a\n")
        w.raw_channel("/b", "pkg/msg/T", "float64 a\n")
    assert not list(tmp_path.iterdir())
