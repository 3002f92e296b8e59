"""Crafted logs (tests/hostile_logs.py) against the log layer and the generic commands.

A crafted log must never run code, never hang, never allocate what it declares without
checking, and end every command with exit 0 or exit 2 and one sentence naming the file.
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cbtools.errors import BadInput
from cbtools.log import LogReader, LogWriter, limits, read_frame, stamp
from cbtools.log.cdr import Codec
from cbtools.log.info import describe
from cbtools.log.msgdef import full_name, is_type_name, parse_msg
from cbtools.log.schema import default_registry, registry_from_definition
from cbtools.stage import run_stage

import hostile_logs
from cbtest import FIXTURES, run_cli

STANDARD = FIXTURES / "log" / "standard.mcap"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hostile")
    t0 = time.perf_counter()
    logs = hostile_logs.corpus(folder)
    assert time.perf_counter() - t0 < 5  # (< 2 s on a quiet machine)
    yield folder, logs
    assert not hostile_logs.marker_path(folder).exists(), "injected code ran"


def _topics(path: Path) -> list[str]:
    try:
        with LogReader(path) as r:
            return r.topics()
    except BadInput:
        return []


# ----------------------------------------------------------------------------- library
def test_every_kind_through_the_reader_raises_only_bad_input(corpus, tmp_path):
    folder, logs = corpus
    for kind, path in sorted(logs.items()):
        try:
            describe(path)
        except BadInput as exc:
            assert str(path) in str(exc), (kind, exc)
            assert "\n" not in str(exc), (kind, exc)
        for topic in _topics(path):
            for action in (lambda p=path, t=topic: list(LogReader(p).messages(t)),
                           lambda p=path, t=topic: read_frame(p, t)):
                try:
                    action()
                except BadInput as exc:
                    assert str(path) in str(exc) and "\n" not in str(exc), (kind, exc)
        for stage, inputs in (("filter", [path]), ("merge", [path, STANDARD])):
            out = tmp_path / f"{kind}.{stage}.mcap"
            try:
                run_stage(stage, inputs, out, {})
            except BadInput as exc:
                assert "\n" not in str(exc), (kind, exc)
                assert not out.exists()
                assert not list(tmp_path.glob(f"{kind}.{stage}.mcap*")), kind
    assert not hostile_logs.marker_path(folder).exists(), "injected code ran"


@pytest.mark.parametrize("kind", ["inject_schema_name", "inject_class_name",
                                  "inject_msg_section", "bad_default"])
def test_injected_code_never_runs(corpus, kind):
    folder, logs = corpus
    with LogReader(logs[kind]) as r:
        for c in r.channels():
            with pytest.raises(BadInput, match=r"topic '/x': schema"):
                r.codec(c.id)
    with pytest.raises(BadInput):
        read_frame(logs[kind], "/x")
    assert not hostile_logs.marker_path(folder).exists()


def test_generated_source_holds_no_name_from_the_log(monkeypatch):
    """Symbols in the generated codec are counters: a type name never reaches the source."""
    from cbtools.log import cdrgen

    sources: list[str] = []
    real = cdrgen._Gen.ns_src
    monkeypatch.setattr(cdrgen._Gen, "ns_src",
                        lambda self, lines: (sources.append("\n".join(lines)), real(self, lines)))
    text = default_registry().definition_text("tf2_msgs/msg/TFMessage")
    Codec("tf2_msgs/msg/TFMessage", registry_from_definition("tf2_msgs/msg/TFMessage", text))
    src = "\n".join(sources)
    for word in ("tf2_msgs", "TFMessage", "geometry_msgs", "Transform", "Header"):
        assert word not in src


@pytest.mark.parametrize("name", [
    "x/msg/T(b, m):\n    pass", "a/b/c", "pkg/msg/", "/msg/T", "Pkg/msg/T", "pkg/msg/t",
    "pkg/msg/T x", "pkg/msg/T\x00", "pkg/msg/Tÿ", "pkg/msg/Т", "pkg//T", "pkg/msg/T/U", "",
    "pkg/msg/" + "T" * 300, "1pkg/T"])
def test_invalid_type_names(name):
    assert not is_type_name(name)
    with pytest.raises(BadInput, match="not a ROS 2 message type name|needs a package"):
        full_name(name)


@pytest.mark.parametrize("name", ["std_msgs/msg/String", "std_msgs/String", "pkg2/msg/T1",
                                  "example_interfaces/action/Fibonacci_FeedbackMessage",
                                  "pkg/srv/AddTwoInts_Request"])
def test_valid_type_names(name):
    assert is_type_name(name)
    assert full_name(name).count("/") == 2


@pytest.mark.parametrize("line, why", [
    ("int32 class", "not valid"), ("int32 _x", "not valid"), ("int32 x-y", "not valid"),
    ("int32 ÿ", "not valid"), ("int32 to_dict", "not valid"), ("float64 x nan_or_code()", "not a float64"),
    ("int8 x 200", "int8"), ("uint8 x -1", "uint8"), ("bool b maybe", "bool"),
    ("float64[0] x", "no elements"), ("float64[99999999] x", "longer than"),
    ("string[200000] s", "longer than"), ("pkg/T(x) y", "not valid"), ("int32[<=] x", "bound"),
    ("float64<=3 x", "only strings"), ("x", "expected"), ("int32 a\nint32 a", "twice"),
    ("Foo bar", None)])
def test_parse_refuses_what_ros_2_does_not_allow(line, why):
    if why is None:  # a valid line: a field of a type the definition must then include
        assert parse_msg("pkg/msg/T", line).fields[0].type == "pkg/msg/Foo"
        return
    with pytest.raises(BadInput, match=why):
        parse_msg("pkg/msg/T", line)


def test_parse_accepts_ros_1_style_names_and_numeric_defaults():
    t = parse_msg("pkg/msg/T", "float64[9] K\nint32 x 0x10\nfloat64 y nan\nfloat32 z -1e-3\n"
                  "bool b True\nstring s \"hi # there\"\nint32 CONST=7\nuint8 LIMIT = 3")
    assert [f.name for f in t.fields] == ["K", "x", "y", "z", "b", "s"]
    codec = Codec("pkg/msg/T", registry_from_definition("pkg/msg/T", t.text))
    m = codec.decode(codec.encode({"K": [0.0] * 9}))
    assert m.x == 16 and math.isnan(m.y) and m.z == pytest.approx(-1e-3) and m.b is True


def test_recursive_undefined_deep_and_exponential_schemas(corpus):
    _, logs = corpus
    for kind, why in (("recursive_schema", "recursive"), ("self_sequence_schema", "recursive"),
                      ("undefined_dependency", "does not include"),
                      ("deep_nesting", "MAX_NESTING_DEPTH"),
                      ("exponential_schema", "MAX_FLAT_FIELDS"),
                      ("huge_schema_text", "MAX_SCHEMA_BYTES"),
                      ("huge_fixed_array", "longer than"),
                      ("schema_not_utf8", "not UTF-8"),
                      ("garbage_schema_text", "line 1"),
                      ("schema_text_of_other_type", "not sensor_msgs/msg/JointState's"),
                      ("no_schema_channel", "has no schema"),
                      ("other_encoding", "expected ros2msg/cdr")):
        t0 = time.perf_counter()
        with LogReader(logs[kind]) as r:
            c = r.channels()[0]
            with pytest.raises(BadInput, match=why) as info:
                r.codec(c.id)
        assert str(logs[kind]) in str(info.value) and f"topic '{c.topic}'" in str(info.value)
        assert time.perf_counter() - t0 < 2, kind


@pytest.mark.parametrize("kind, why", [
    ("truncated_cdr", "ends inside the message"), ("overlong_cdr", "bytes after the end"),
    ("empty_payload", "shorter than the CDR header"),
    ("huge_sequence_count", "MAX_OBJECT_ELEMENTS"), ("huge_string_length", "exceeds the"),
    ("invalid_utf8_string", "not UTF-8"), ("xcdr2_payload", "XCDR2"),
    ("joint_state_1e6_names", "MAX_OBJECT_ELEMENTS")])
def test_bad_payloads_name_file_topic_and_time(corpus, kind, why):
    _, logs = corpus
    t0 = time.perf_counter()
    with LogReader(logs[kind]) as r:
        topic = r.topics()[0]
        with pytest.raises(BadInput, match=why) as info:
            list(r.messages())
    text = str(info.value)
    assert text.startswith(f"{logs[kind]}: topic '{topic}': message at 1000000000 ns")
    with pytest.raises(BadInput, match=why):
        read_frame(logs[kind], topic)
    assert time.perf_counter() - t0 < 3, kind  # bounded up front: no 10^6-name decode


def test_sequence_count_is_bounded_before_allocating():
    codec = Codec("sensor_msgs/msg/JointState", default_registry())
    head = codec.encode({})[:20]  # encapsulation, stamp, frame_id '': the names count is next
    t0 = time.perf_counter()
    for count, why in ((4_000_000_000, "MAX_OBJECT_ELEMENTS"), (90_000, "exceeds the 1000")):
        with pytest.raises(BadInput, match=why):
            codec.decode(head + struct.pack("<I", count) + bytes(1000))
    no_names = head + struct.pack("<I", 0)  # then the positions count: numbers, bounded too
    for n_bytes in (0, 8, 1000):
        with pytest.raises(BadInput, match="ends inside the message"):
            codec.decode(no_names + struct.pack("<I", 4_000_000_000) + bytes(n_bytes))
    assert time.perf_counter() - t0 < 0.5


def test_big_endian_payloads_decode_like_little_endian(corpus):
    _, logs = corpus
    with LogReader(logs["big_endian"]) as r:
        msgs = list(r.messages())
    js = [m.msg for m in msgs if m.topic == "/joint_states"]
    assert [m.name for m in js[:1]] == [["A1", "A2", "A3", "A4", "A5", "A6"]]
    assert js[0].position.tolist() == pytest.approx([0.1 * i for i in range(6)])
    assert js[0].position.dtype == np.float64 and js[0].position.dtype.isnative
    imu = next(m.msg for m in msgs if m.topic == "/imu")
    assert imu.linear_acceleration.z == 9.81 and imu.orientation.w == 1.0
    assert [m.msg.data for m in msgs if m.topic == "/status"] == ["big 0", "big 1", "big 2"]
    frame = read_frame(logs["big_endian"], "/joint_states")
    assert frame["name"][0].to_list() == ["A1", "A2", "A3", "A4", "A5", "A6"]
    assert frame["header_stamp_sec"].to_list() == [1, 1, 1]


def test_big_endian_matches_mcap_ros2():
    from mcap_ros2._dynamic import generate_dynamic

    reg = default_registry()
    for type_name, msg in (("sensor_msgs/msg/JointState", hostile_logs._joint_state(5, 3)),
                           ("sensor_msgs/msg/Imu", hostile_logs._imu(7)),
                           ("std_msgs/msg/String", {"data": "grüß"}),
                           ("sensor_msgs/msg/Image", {"data": b"\x01\x02\x03", "step": 3})):
        codec = Codec(type_name, reg)
        be = codec.encode_big_endian(msg)
        assert be[:4] == b"\x00\x00\x00\x00"
        ref = generate_dynamic(type_name, reg.definition_text(type_name))[type_name](be)
        mine = codec.decode(be)
        assert mine == codec.decode(codec.encode(msg))
        _same(mine, ref)  # mcap_ros2 reads our big-endian bytes the same way


def _same(a, b):
    if hasattr(b, "__slots__") and not isinstance(b, (str, bytes)):
        for name in b.__slots__:
            _same(getattr(a, name), getattr(b, name))
    elif isinstance(b, list) and b and hasattr(b[0], "__slots__"):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    else:
        assert np.array_equal(np.asarray(a), np.asarray(b)), (a, b)


@pytest.mark.parametrize("kind", ["corrupt_zstd", "corrupt_lz4", "corrupt_uncompressed_chunk",
                                  "chunk_size_bomb"])
def test_corrupt_chunks_name_file_and_chunk_offset(corpus, kind, tmp_path):
    _, logs = corpus
    path = logs[kind]
    for action in (lambda: list(LogReader(path).messages()),
                   lambda: read_frame(path, "/joint_states"),
                   lambda: describe(path),
                   lambda: run_stage("filter", [path], tmp_path / "f.mcap", {}),
                   lambda: run_stage("merge", [STANDARD, path], tmp_path / "m.mcap", {})):
        with pytest.raises(BadInput, match=rf"^{path}: chunk at offset \d+"):
            action()
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("kind", ["no_statistics", "no_message_index", "unchunked"])
def test_counts_without_statistics(corpus, kind):
    _, logs = corpus
    summary = describe(logs[kind])
    assert {c["topic"]: c["count"] for c in summary["channels"]} == {
        "/imu": 5, "/joint_states": 5, "/status": 5, "/tool/pose": 5}
    assert summary["message_count"] == 20
    assert summary["start_ns"] == 1_000_000_000 and summary["end_ns"] == 1_400_000_000
    with LogReader(logs[kind]) as r:  # without reading the chunks: the index, if any
        counts = {c.topic: c.count for c in r.channels()}
    assert counts["/imu"] == {"no_statistics": 5, "no_message_index": None, "unchunked": 5}[kind]
    assert len(read_frame(logs[kind], "/joint_states")) == 5


def test_merge_refuses_one_type_name_with_two_definitions(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    with LogWriter(a) as w:
        w.write("/js", "sensor_msgs/msg/JointState", {"name": ["j"], "position": [1.0]}, 1)
    text = "float64 only_one_field\n"
    log = hostile_logs._Log(b)
    log.message(log.channel("/js", "sensor_msgs/msg/JointState", text), 2, bytes(4) + bytes(8))
    log.close()
    with pytest.raises(BadInput) as info:
        run_stage("merge", [a, b], tmp_path / "m.mcap", {})
    assert str(a) in str(info.value) and str(b) in str(info.value)
    assert "'/js'" in str(info.value) and "sensor_msgs/msg/JointState" in str(info.value)
    c = tmp_path / "c.mcap"  # another topic with the same type name, its own definition
    log = hostile_logs._Log(c)
    log.message(log.channel("/other", "sensor_msgs/msg/JointState", text), 2, bytes(12))
    log.close()
    with pytest.raises(BadInput, match="one definition per type name"):
        run_stage("merge", [a, c], tmp_path / "m.mcap", {})
    assert not list(tmp_path.glob("m.mcap*"))


def test_merge_refuses_one_topic_with_two_types(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    with LogWriter(a) as w:
        w.write("/x", "std_msgs/msg/String", {"data": "a"}, 1)
    with LogWriter(b) as w:
        w.write("/x", "sensor_msgs/msg/JointState", {}, 1)
    with pytest.raises(BadInput, match=r"topic '/x' carries sensor_msgs/msg/JointState, but .*"
                                        r"a\.mcap has it as std_msgs/msg/String"):
        run_stage("merge", [a, b], tmp_path / "m.mcap", {})


def test_merge_of_equal_layouts_with_other_comments_works(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    with LogWriter(a) as w:
        w.write("/s", "std_msgs/msg/String", {"data": "a"}, 1)
    log = hostile_logs._Log(b)
    log.message(log.channel("/s", "std_msgs/msg/String", "# another distro's comment\nstring data"),
                2, b"\x00\x01\x00\x00\x02\x00\x00\x00b\x00")
    log.close()
    run_stage("merge", [a, b], tmp_path / "m.mcap", {})
    with LogReader(tmp_path / "m.mcap") as r:
        assert [m.msg.data for m in r.messages()] == ["a", "b"]


def test_nan_inf_values_are_data_not_errors(corpus):
    _, logs = corpus
    frame = read_frame(logs["nan_inf_values"], "/imu")
    assert math.isnan(frame["linear_acceleration_x"][0])
    assert read_frame(logs["nan_inf_values"], "/tf").height == 4
    with LogReader(logs["nan_inf_values"]) as r:
        assert len(list(r.messages())) == 20


def test_odd_names_stay_one_line(corpus):
    _, logs = corpus
    with LogReader(logs["odd_names"]) as r, pytest.raises(BadInput) as info:
        r.require("/nope\nreally")
    assert "\n" not in str(info.value) and "\\n" in str(info.value)


def test_limits_are_documented_constants():
    assert limits.ALL and all(name.startswith("MAX_") for name in limits.ALL)
    assert limits.MAX_OBJECT_ELEMENTS < 10**6 <= limits.MAX_FIXED_ARRAY_LENGTH
    import inspect

    source = inspect.getsource(limits)
    for name in limits.ALL:
        assert f'{name} = ' in source and '"""' in source.split(f"{name} = ", 1)[1][:400]


def test_frame_refuses_two_fields_on_one_column(tmp_path):
    path = tmp_path / "c.mcap"
    log = hostile_logs._Log(path)
    text = "x_msgs/Inner a\nint32 a_b\n" + "=" * 80 + "\nMSG: x_msgs/Inner\nint32 b\n"
    log.message(log.channel("/c", "x_msgs/msg/C", text), 1, b"\x00\x01\x00\x00" + bytes(8))
    log.close()
    with pytest.raises(BadInput, match="become the column 'a_b'"):
        read_frame(path, "/c")


def test_template_path_still_agrees_after_the_checks(tmp_path):
    path = tmp_path / "js.mcap"
    with LogWriter(path, chunk_size=2048) as w:
        for i in range(200):
            w.write("/js", "sensor_msgs/msg/JointState",
                    {"header": {"stamp": stamp(i), "frame_id": "b"}, "name": ["a", "b"],
                     "position": [i, -i]}, 1000 - i)
            w.write("/other", "std_msgs/msg/String", {"data": "x" * (i % 5)}, i)
    df = read_frame(path, "/js")
    assert df["log_time"].is_sorted() and df.height == 200
    assert df["position"][0].to_list() == [199.0, -199.0]
    with LogReader(path) as r:
        ts = [m.log_time_ns for m in r.messages()]
    assert ts == sorted(ts) and len(ts) == 400


# ----------------------------------------------------------------------------- the CLI
CLI_CASES = {
    "info": ["inject_schema_name", "corrupt_zstd", "corrupt_lz4", "no_message_index",
             "odd_names", "garbage_provenance"],
    "export": ["inject_schema_name", "inject_class_name", "garbage_schema_text",
               "recursive_schema", "truncated_cdr", "overlong_cdr", "corrupt_zstd",
               "corrupt_lz4", "joint_state_1e6_names", "schema_text_of_other_type",
               "big_endian", "nan_inf_values"],
    "filter": ["inject_schema_name", "corrupt_zstd", "corrupt_lz4", "duplicate_topic_types",
               "no_statistics"],
    "merge": ["inject_schema_name", "corrupt_lz4", "schema_text_of_other_type"],
    "view": ["corrupt_zstd", "corrupt_lz4", "exponential_schema", "inject_schema_name",
             "big_endian"],
}
EXPECT_OK = {"no_message_index", "odd_names", "garbage_provenance", "big_endian",
             "nan_inf_values", "no_statistics"}
INFO_OK = {"inject_schema_name"}  # info lists channels; it builds no codec, so runs nothing


def _argv(command: str, log: Path, out: Path) -> list:
    topic = (_topics(log) or ["/x"])[0]
    return {"info": ["info", log, "--json"],
            "export": ["export", log, "-t", topic, "-f", "csv", "-o", out],
            "filter": ["filter", log, "-o", out],
            "merge": ["merge", log, STANDARD, "-o", out],
            "view": ["view", log, "--save", out]}[command]


@pytest.mark.timeout(600)
@pytest.mark.parametrize("command", sorted(CLI_CASES))
def test_cli_over_crafted_logs(corpus, tmp_path, command):
    folder, logs = corpus
    problems = []
    for kind in CLI_CASES[command]:
        cwd = tmp_path / kind
        cwd.mkdir()
        out = cwd / {"export": "out.csv", "view": "out.rrd"}.get(command, "out.mcap")
        exe = Path(sys.executable).parent / "cbtools"
        try:
            r = subprocess.run([str(exe), *map(str, _argv(command, logs[kind], out))],
                               check=False, capture_output=True, text=True, cwd=cwd, timeout=120,
                               env={**__import__("os").environ, "NO_COLOR": "1"})
        except subprocess.TimeoutExpired:
            problems.append(f"{command} {kind}: still running after 120 s")
            continue
        err = [ln for ln in r.stderr.splitlines()
               if ln.strip() and "re_mcap" not in ln and "re_importer" not in ln]
        expected = 0 if kind in EXPECT_OK or (command == "info" and kind in INFO_OK) else 2
        if r.returncode != expected:
            problems.append(f"{command} {kind}: exit {r.returncode}, expected {expected}: "
                            f"{r.stderr[-800:]}")
        if "Traceback" in r.stderr:
            problems.append(f"{command} {kind}: traceback:\n{r.stderr[-1500:]}")
        if r.returncode == 2:
            if len(err) != 1 or not err[0].startswith("cbtools: error: "):
                problems.append(f"{command} {kind}: expected one line, got {r.stderr!r}")
            elif str(logs[kind]) not in err[0]:
                problems.append(f"{command} {kind}: the error does not name the file: {err[0]}")
            left = sorted(p.name for p in cwd.iterdir())
            if left:
                problems.append(f"{command} {kind}: left {left} behind")
        if kind.startswith("corrupt") and r.returncode == 2 and "chunk at offset" not in r.stderr:
            problems.append(f"{command} {kind}: no chunk offset in {r.stderr!r}")
        if command == "info" and r.returncode == 0:
            assert json.loads(r.stdout)["message_count"] > 0
    assert not hostile_logs.marker_path(folder).exists(), "injected code ran"
    assert not problems, "\n".join(problems)


def test_cli_error_is_one_line_for_a_multiline_schema_name(corpus, tmp_path):
    folder, logs = corpus
    r = run_cli("export", logs["inject_schema_name"], "-t", "/x", "-o", tmp_path / "x.csv")
    assert r.returncode == 2 and "is not a ROS 2 message type name" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not list(tmp_path.iterdir())
    r = run_cli("info", logs["inject_schema_name"])  # shown, escaped, on one table row
    assert r.returncode == 0 and "\\n" in r.stdout
    assert not hostile_logs.marker_path(folder).exists()


def test_other_versions_of_a_known_type(tmp_path):
    """A definition that lacks the last fields of the registry's (an older cbtools) decodes
    with those at their defaults; one that appends fields (a newer one) keeps them; another
    type's text under the name is refused."""
    js = default_registry().get("sensor_msgs/msg/JointState").text
    older = js.replace("float64[] effort", "")
    newer = js + "\nuint32 extra\n"
    path = tmp_path / "v.mcap"
    log = hostile_logs._Log(path)
    deps = default_registry().definition_text("sensor_msgs/msg/JointState").split(
        "=" * 80, 1)[1]
    for topic, text in (("/old", older), ("/new", newer)):
        full = text + "\n" + "=" * 80 + deps
        own = Codec("sensor_msgs/msg/JointState",
                    registry_from_definition("sensor_msgs/msg/JointState", full))
        data = own.encode({"name": ["j"], "position": [1.5], "extra": 7})
        log.message(log.channel(topic, "sensor_msgs/msg/JointState", full), 1, data)
    log.close()
    with LogReader(path) as r:
        msgs = {m.topic: m.msg for m in r.messages()}
    assert msgs["/old"].name == ["j"] and msgs["/old"].position.tolist() == [1.5]
    assert msgs["/old"].effort.tolist() == [] and msgs["/new"].extra == 7
    assert read_frame(path, "/old")["effort"].to_list() == [[]]
