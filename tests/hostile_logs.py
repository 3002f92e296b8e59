"""Crafted MCAP logs: every kind of bad (or merely odd) input a log reader must survive.

    >>> from hostile_logs import corpus, marker_path
    >>> logs = corpus(tmp_path)          # {"kind": Path}, built in well under 2 s
    >>> assert not marker_path(tmp_path).exists()   # no injected code ran

Nothing is checked in: the records are written here with `mcap.writer.Writer` directly
(arbitrary schema names, definition texts and payload bytes), and chunks are corrupted
after writing. Every command that reads a log must end on each of these with exit 0 or 2,
one line on stderr, no traceback, no output left on failure, and never create
`marker_path(folder)`: the code-injection logs carry Python that would create it if any
reader ever executed a name from a log.

Kinds (`KINDS` describes each): garbage and invalid schemas, code-injection names,
recursive / undefined / too deep / exponential / oversized definitions, truncated,
overlong, non-UTF-8 and big-endian CDR, absurd sequence counts, corrupt zstd and lz4
chunks, a chunk declaring an absurd size, NaN/inf/zero-norm values in standard types,
a JointState with 10^6 joint names, duplicate topics with different types, a log without
statistics (and one without message indexes), odd topic/attachment names, garbage
provenance.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

from mcap.writer import CompressionType, IndexType, Writer

MARKER_NAME = "INJECTED_CODE_RAN"

KINDS = {
    "garbage_schema_text": "a JointState channel whose definition text is not .msg at all",
    "invalid_schema_name": "a schema name that is no ROS 2 type name",
    "inject_schema_name": "a schema name that closes the generated codec and calls Python",
    "inject_class_name": "a three-part name with Python in the type part (old class symbol)",
    "inject_msg_section": "a MSG: section and field type crafted as code",
    "keyword_field_name": "a field named like a Python keyword (`int32 class`)",
    "bad_default": "a numeric field whose default value is Python code",
    "nan_default": "float defaults nan/inf and an int default out of range",
    "huge_fixed_array": "a definition declaring float64[4000000000]",
    "recursive_schema": "A contains B contains A",
    "self_sequence_schema": "A contains A[] (a recursive sequence)",
    "undefined_dependency": "a field of a type the definition does not include",
    "deep_nesting": "a chain of 300 nested types",
    "exponential_schema": "12 levels of 10 fields each: 10^12 fields once inlined",
    "huge_schema_text": "a 2 MiB definition",
    "schema_not_utf8": "a definition that is not UTF-8",
    "schema_text_of_other_type": "/joint_states says JointState, its text is a String's",
    "no_schema_channel": "a channel with schema id 0",
    "other_encoding": "a jsonschema/json channel",
    "truncated_cdr": "JointState payloads cut in half",
    "overlong_cdr": "String payloads with 4 KiB of trailing garbage",
    "empty_payload": "zero-byte and 2-byte payloads",
    "huge_sequence_count": "a JointState whose name count is 0xFFFFFFFF",
    "huge_string_length": "a String whose length field is 0xFFFFFFF0",
    "invalid_utf8_string": "a String payload that is not UTF-8",
    "xcdr2_payload": "encapsulation 00 07 (XCDR2)",
    "big_endian": "JointState, Imu and String in big-endian CDR (00 00): valid",
    "corrupt_zstd": "a zstd chunk with flipped bytes",
    "corrupt_lz4": "an lz4 chunk with flipped bytes",
    "corrupt_uncompressed_chunk": "an uncompressed chunk whose record lengths are garbage",
    "chunk_size_bomb": "a chunk declaring 2^40 bytes uncompressed",
    "nan_inf_values": "NaN/inf/zero-norm values in Imu, PoseStamped, TFMessage, CameraInfo, "
                      "JointState (and names/positions of different lengths): valid CDR",
    "joint_state_1e6_names": "one JointState with 10^6 joint names",
    "duplicate_topic_types": "one topic on two channels with different types",
    "no_statistics": "a valid log written without a statistics record",
    "no_message_index": "a valid log without statistics or message indexes",
    "unchunked": "a valid log without chunks",
    "odd_names": "topic and attachment names with markup, newlines, escapes, ../ paths",
    "garbage_provenance": "a cbtools.stage metadata record whose JSON has the wrong shapes",
    "unknown_channel_message": "a message on a channel id that was never registered",
}


def marker_path(folder: Path) -> Path:
    """The file the injected code would create (in the corpus folder itself)."""
    return Path(folder) / MARKER_NAME


# ----------------------------------------------------------------------------- encoding
def _registry():
    from cbtools.log.schema import default_registry

    return default_registry()


def _text(type_name: str) -> bytes:
    return _registry().definition_text(type_name).encode()


def _encode(type_name: str, msg: dict, big_endian: bool = False) -> bytes:
    from cbtools.log.cdr import codec_for

    codec = codec_for(type_name, _registry())
    return codec.encode_big_endian(msg) if big_endian else codec.encode(msg)


def _hdr(t: int, frame: str = "world") -> dict:
    return {"stamp": {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000},
            "frame_id": frame}


def _joint_state(t: int, n: int = 6) -> dict:
    return {"header": _hdr(t, ""), "name": [f"A{i + 1}" for i in range(n)],
            "position": [0.1 * i for i in range(n)], "velocity": [0.0] * n, "effort": []}


def _imu(t: int) -> dict:
    return {"header": _hdr(t, "tool0"), "orientation": {"w": 1.0},
            "orientation_covariance": [0.0] * 9, "angular_velocity": {"z": 0.5},
            "angular_velocity_covariance": [0.0] * 9,
            "linear_acceleration": {"z": 9.81}, "linear_acceleration_covariance": [0.0] * 9}


def _pose(t: int, q=(0.0, 0.0, 0.0, 1.0), p=(0.1, 0.0, 1.0)) -> dict:
    return {"header": _hdr(t), "pose": {
        "position": dict(zip("xyz", p)), "orientation": dict(zip("xyzw", q))}}


T0 = 1_000_000_000
STEP = 100_000_000


# ----------------------------------------------------------------------------- writing
class _Log:
    """A thin wrapper over mcap's Writer: arbitrary schemas, channels and payload bytes."""

    def __init__(self, path: Path, *, compression=CompressionType.ZSTD, chunk_size=1 << 20,
                 **kwargs):
        self.path = path
        self.f = open(path, "wb")  # noqa: SIM115 - the log owns the handle; close() closes it
        self.w = Writer(self.f, compression=compression, chunk_size=chunk_size, **kwargs)
        self.w.start(profile="ros2", library="hostile_logs")
        self.schemas: dict[tuple, int] = {}

    def channel(self, topic: str, name: str, text: bytes | str, *, encoding="ros2msg",
                message_encoding="cdr") -> int:
        data = text.encode() if isinstance(text, str) else text
        key = (name, data, encoding)
        if key not in self.schemas:
            self.schemas[key] = self.w.register_schema(name=name, encoding=encoding, data=data)
        return self.w.register_channel(topic=topic, message_encoding=message_encoding,
                                       schema_id=self.schemas[key])

    def standard(self, topic: str, type_name: str) -> int:
        return self.channel(topic, type_name, _text(type_name))

    def message(self, cid: int, t: int, data: bytes, seq: int = 0) -> None:
        self.w.add_message(channel_id=cid, log_time=t, publish_time=t, data=data, sequence=seq)

    def close(self) -> Path:
        self.w.finish()
        self.f.close()
        return self.path


def _one_channel(path: Path, name: str, text, payloads: list[bytes], topic: str = "/x",
                 **kwargs) -> Path:
    log = _Log(path, **kwargs)
    cid = log.channel(topic, name, text)
    for i, data in enumerate(payloads):
        log.message(cid, T0 + i * STEP, data, i)
    return log.close()


def _standard_log(path: Path, n: int = 5, **kwargs) -> Path:
    """A small valid log of standard types (JointState, PoseStamped, Imu, String)."""
    log = _Log(path, **kwargs)
    js = log.standard("/joint_states", "sensor_msgs/msg/JointState")
    ps = log.standard("/tool/pose", "geometry_msgs/msg/PoseStamped")
    imu = log.standard("/imu", "sensor_msgs/msg/Imu")
    st = log.standard("/status", "std_msgs/msg/String")
    for i in range(n):
        t = T0 + i * STEP
        log.message(js, t, _encode("sensor_msgs/msg/JointState", _joint_state(t)), i)
        log.message(ps, t, _encode("geometry_msgs/msg/PoseStamped", _pose(t)), i)
        log.message(imu, t, _encode("sensor_msgs/msg/Imu", _imu(t)), i)
        log.message(st, t, _encode("std_msgs/msg/String", {"data": f"sample {i}"}), i)
    return log.close()


def _chunk_data_span(path: Path) -> tuple[int, int, int]:
    """(chunk record offset, offset of its compressed data, data length) of the first chunk."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        idx = make_reader(f).get_summary().chunk_indexes[0]
        f.seek(idx.chunk_start_offset + 9 + 8 + 8 + 8 + 4)
        clen = struct.unpack("<I", f.read(4))[0]
        start = idx.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + clen
        f.seek(start)
        dlen = struct.unpack("<Q", f.read(8))[0]
    return idx.chunk_start_offset, start + 8, dlen


def _corrupt_chunk(path: Path, out: Path) -> Path:
    data = bytearray(path.read_bytes())
    _, start, dlen = _chunk_data_span(path)
    for i in range(start + dlen // 4, start + dlen // 4 + max(8, dlen // 3)):
        data[i] ^= 0x5A
    out.write_bytes(bytes(data))
    return out


def _injection(marker: Path) -> str:
    """Python that creates `marker`, written without a '/' (names are split on it)."""
    return (f"__import__('pathlib').Path(bytes.fromhex('{str(marker).encode().hex()}')"
            ".decode()).write_text('injected')")


# ----------------------------------------------------------------------------- the corpus
def corpus(folder: Path) -> dict[str, Path]:
    """Write every kind of crafted log into `folder`; {kind: path} (see KINDS)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    marker = marker_path(folder)
    code = _injection(marker)
    out: dict[str, Path] = {}

    def p(kind: str) -> Path:
        out[kind] = folder / f"{kind}.mcap"
        return out[kind]

    string_text = _text("std_msgs/msg/String")
    hello = _encode("std_msgs/msg/String", {"data": "hello"})
    js_text = _text("sensor_msgs/msg/JointState")
    js = [_encode("sensor_msgs/msg/JointState", _joint_state(T0 + i * STEP)) for i in range(3)]

    # --- schemas
    _one_channel(p("garbage_schema_text"), "sensor_msgs/msg/JointState",
                 "this is { not a ros2msg definition ]]\n\x00\x01 at all", js,
                 topic="/joint_states")
    _one_channel(p("invalid_schema_name"), "not a type name!", string_text, [hello])
    _one_channel(p("inject_schema_name"),
                 f"x/msg/T(b, m):\n    pass\n{code}\ndef _y", "string data", [hello])
    _one_channel(p("inject_class_name"),
                 f"x/msg/T(buf, o):\n    pass\n{code}\ndef _z", "string data", [hello])
    _one_channel(p("inject_msg_section"), "x_msgs/msg/Outer",
                 "x_msgs/Inner(b,m):pass;__import__ inner\n" + "=" * 80 +
                 f"\nMSG: x_msgs/Inner(b,m):pass;{code.replace(' ', '')}\nstring data\n",
                 [hello])
    _one_channel(p("keyword_field_name"), "x_msgs/msg/K", "int32 class\nfloat64 lambda\n",
                 [b"\x00\x01\x00\x00" + bytes(16)])
    _one_channel(p("bad_default"), "x_msgs/msg/D", f"float64 x {code}\nint32 y 0x\n",
                 [b"\x00\x01\x00\x00" + bytes(16)])
    _one_channel(p("nan_default"), "x_msgs/msg/N", "float64 x nan\nfloat64 y inf\nuint8 z 300\n",
                 [b"\x00\x01\x00\x00" + bytes(24)])
    _one_channel(p("huge_fixed_array"), "x_msgs/msg/F", "float64[4000000000] x\n",
                 [b"\x00\x01\x00\x00" + bytes(64)])
    _one_channel(p("recursive_schema"), "x_msgs/msg/A",
                 "x_msgs/B b\n" + "=" * 80 + "\nMSG: x_msgs/B\nx_msgs/A a\n", [hello])
    _one_channel(p("self_sequence_schema"), "x_msgs/msg/Tree", "x_msgs/Tree[] children\n",
                 [b"\x00\x01\x00\x00" + struct.pack("<I", 1) * 64])
    _one_channel(p("undefined_dependency"), "x_msgs/msg/Outer", "x_msgs/Missing inner\n",
                 [hello])
    deep = "x_msgs/L1 next\n" + "".join(
        f"{'=' * 80}\nMSG: x_msgs/L{i}\nx_msgs/L{i + 1} next\n" for i in range(1, 300)) + \
        f"{'=' * 80}\nMSG: x_msgs/L300\nuint8 leaf\n"
    _one_channel(p("deep_nesting"), "x_msgs/msg/L0", deep, [b"\x00\x01\x00\x00\x01"])
    expo = "".join(f"x_msgs/E1 f{j}\n" for j in range(10)) + "".join(
        f"{'=' * 80}\nMSG: x_msgs/E{i}\n" + "".join(f"x_msgs/E{i + 1} f{j}\n" for j in range(10))
        for i in range(1, 12)) + f"{'=' * 80}\nMSG: x_msgs/E12\nfloat64 v\n"
    _one_channel(p("exponential_schema"), "x_msgs/msg/E0", expo, [b"\x00\x01\x00\x00" + bytes(8)])
    _one_channel(p("huge_schema_text"), "std_msgs/msg/String",
                 "# padding\n" * (2 * 2**20 // 10) + "string data\n", [hello])
    _one_channel(p("schema_not_utf8"), "std_msgs/msg/String", b"string data # \xff\xfe\xfd\n",
                 [hello])
    _one_channel(p("schema_text_of_other_type"), "sensor_msgs/msg/JointState", string_text, js,
                 topic="/joint_states")
    log = _Log(p("no_schema_channel"))
    log.message(log.w.register_channel(topic="/raw", message_encoding="cdr", schema_id=0),
                T0, hello)
    log.close()
    log = _Log(p("other_encoding"))
    log.message(log.channel("/json", "Thing", b'{"type": "object"}', encoding="jsonschema",
                            message_encoding="json"), T0, b'{"a": 1}')
    log.close()

    # --- payloads
    _one_channel(p("truncated_cdr"), "sensor_msgs/msg/JointState", js_text,
                 [d[: len(d) // 2] for d in js], topic="/joint_states")
    _one_channel(p("overlong_cdr"), "std_msgs/msg/String", string_text,
                 [hello + b"\xab" * 4096] * 2)
    _one_channel(p("empty_payload"), "std_msgs/msg/String", string_text, [b"", b"\x00\x01"])
    head = js[0][:4 + 8]  # encapsulation, stamp
    frame = struct.pack("<I", 1) + b"\x00\x00\x00\x00"  # frame_id "" (+ padding)
    _one_channel(p("huge_sequence_count"), "sensor_msgs/msg/JointState", js_text,
                 [head + frame + struct.pack("<I", 0xFFFFFFFF) + bytes(32)],
                 topic="/joint_states")
    _one_channel(p("huge_string_length"), "std_msgs/msg/String", string_text,
                 [b"\x00\x01\x00\x00" + struct.pack("<I", 0xFFFFFFF0) + b"abc\x00"])
    _one_channel(p("invalid_utf8_string"), "std_msgs/msg/String", string_text,
                 [b"\x00\x01\x00\x00" + struct.pack("<I", 5) + b"\xff\xfe\xc3(\x00"])
    _one_channel(p("xcdr2_payload"), "std_msgs/msg/String", string_text,
                 [b"\x00\x07" + hello[2:]])
    log = _Log(p("big_endian"))
    cj = log.standard("/joint_states", "sensor_msgs/msg/JointState")
    ci = log.standard("/imu", "sensor_msgs/msg/Imu")
    cs = log.standard("/status", "std_msgs/msg/String")
    for i in range(3):
        t = T0 + i * STEP
        log.message(cj, t, _encode("sensor_msgs/msg/JointState", _joint_state(t), True), i)
        log.message(ci, t, _encode("sensor_msgs/msg/Imu", _imu(t), True), i)
        log.message(cs, t, _encode("std_msgs/msg/String", {"data": f"big {i}"}, True), i)
    log.close()

    # --- container
    _corrupt_chunk(_standard_log(folder / "_clean_zstd.tmp"), p("corrupt_zstd"))
    _corrupt_chunk(_standard_log(folder / "_clean_lz4.tmp", compression=CompressionType.LZ4),
                   p("corrupt_lz4"))
    _corrupt_chunk(_standard_log(folder / "_clean_none.tmp", compression=CompressionType.NONE),
                   p("corrupt_uncompressed_chunk"))
    for tmp in folder.glob("_clean_*.tmp"):
        tmp.unlink()
    bomb = bytearray(_standard_log(p("chunk_size_bomb")).read_bytes())
    chunk_at, _, _ = _chunk_data_span(out["chunk_size_bomb"])
    struct.pack_into("<Q", bomb, chunk_at + 9 + 16, 1 << 40)
    out["chunk_size_bomb"].write_bytes(bytes(bomb))

    # --- values
    log = _Log(p("nan_inf_values"))
    nan, inf = math.nan, math.inf
    cj = log.standard("/joint_states", "sensor_msgs/msg/JointState")
    ci = log.standard("/imu", "sensor_msgs/msg/Imu")
    cp = log.standard("/tool/pose", "geometry_msgs/msg/PoseStamped")
    ct = log.standard("/tf", "tf2_msgs/msg/TFMessage")
    cc = log.standard("/camera/camera_info", "sensor_msgs/msg/CameraInfo")
    for i in range(4):
        t = T0 + i * STEP
        jsm = _joint_state(t)
        jsm["position"] = [nan, inf, -inf, 0.0, 1e308, -0.0][: 6 - i]  # shorter than names
        log.message(cj, t, _encode("sensor_msgs/msg/JointState", jsm), i)
        imu = _imu(t)
        imu["orientation"] = [{"x": nan}, {"w": 0.0}, {"x": inf, "w": 1.0}, {"w": 1e-300}][i]
        imu["linear_acceleration"] = {"x": nan, "y": inf, "z": -inf}
        imu["orientation_covariance"] = [-1.0] + [nan] * 8
        log.message(ci, t, _encode("sensor_msgs/msg/Imu", imu), i)
        q = [(0.0, 0.0, 0.0, 0.0), (nan, 0.0, 0.0, 1.0), (inf, 0.0, 0.0, 0.0), (1e200, 1e200, 0, 0)][i]
        log.message(cp, t, _encode("geometry_msgs/msg/PoseStamped",
                                   _pose(t, q, (nan, inf, -inf))), i)
        log.message(ct, t, _encode("tf2_msgs/msg/TFMessage", {"transforms": [
            {"header": _hdr(t, "world"), "child_frame_id": "tool0",
             "transform": {"translation": {"x": nan, "y": inf}, "rotation": dict(zip("xyzw", q))}},
            {"header": _hdr(t, "tool0"), "child_frame_id": "world",  # a cycle
             "transform": {"rotation": {"w": 0.0}}},
            {"header": _hdr(t, ""), "child_frame_id": "",
             "transform": {"rotation": {"w": 1.0}}}]}), i)
        log.message(cc, t, _encode("sensor_msgs/msg/CameraInfo", {
            "header": _hdr(t, "camera_optical"), "height": 0, "width": 2**32 - 1,
            "distortion_model": "plumb_bob", "d": [nan] * 5, "k": [0.0] * 9,
            "r": [inf] * 9, "p": [nan] * 12}), i)
    log.close()
    names = struct.pack("<I", 2) + b"j\x00" + b"\x00\x00"  # "j" + NUL, padded to 4
    big = (js[0][:4 + 8] + struct.pack("<I", 1) + b"\x00\x00\x00\x00"
           + struct.pack("<I", 10**6) + names * 10**6
           + struct.pack("<I", 0) + struct.pack("<I", 0) + struct.pack("<I", 0))
    _one_channel(p("joint_state_1e6_names"), "sensor_msgs/msg/JointState", js_text, [big],
                 topic="/joint_states")
    log = _Log(p("duplicate_topic_types"))
    a = log.standard("/dup", "std_msgs/msg/String")
    b = log.standard("/dup", "sensor_msgs/msg/JointState")
    log.message(a, T0, hello)
    log.message(b, T0 + STEP, js[0])
    log.close()
    _standard_log(p("no_statistics"), use_statistics=False)
    _standard_log(p("no_message_index"), use_statistics=False, index_types=IndexType.CHUNK)
    _standard_log(p("unchunked"), use_chunking=False)

    # --- names and metadata
    log = _Log(p("odd_names"))
    for topic in ("/[bold red]markup[/]", "/new\nline", "/esc\x1b[31mred", "/ünïcødé", "", "/"):
        log.message(log.standard(topic, "std_msgs/msg/String"), T0, hello)
    for name in ("../../escape.txt", "/etc/passwd", "a\nb", "[red]x[/]"):
        log.w.add_attachment(create_time=0, log_time=T0, name=name, media_type="text/plain",
                             data=b"attachment")
    log.close()
    log = _Log(p("garbage_provenance"))
    log.message(log.standard("/status", "std_msgs/msg/String"), T0, hello)
    log.w.add_metadata("cbtools.stage", {"stage": "[red]x", "params": "[1, 2", "inputs": "[1, 2]",
                                         "seed": "\x1b[2J", "start_time": "", "end_time": ""})
    log.close()
    log = _Log(p("unknown_channel_message"))
    good = log.standard("/status", "std_msgs/msg/String")
    log.message(good, T0, hello)
    log.message(good + 77, T0 + STEP, hello)
    log.close()
    assert set(out) == set(KINDS), sorted(set(out) ^ set(KINDS))
    return out
