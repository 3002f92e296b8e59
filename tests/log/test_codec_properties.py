"""Property tests of the schema parser and the generated CDR codecs (hypothesis).

* Random message types (valid ROS 2 names, primitives, strings, bounded strings, fixed
  arrays, sequences, bounded sequences, nested types, constants, comments) and random
  messages of them: encode -> decode gives the message back, the bytes are those of
  mcap_ros2's encoder, and the big-endian encoding decodes to the same message.
* Random bytes, random mutations of valid payloads, and random definition texts: the
  decoder and the parser raise nothing but BadInput.
"""

from __future__ import annotations

import keyword
import struct

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from cbtools.errors import BadInput
from cbtools.log.cdr import Codec
from cbtools.log.message import Message
from cbtools.log.msgdef import parse_msg
from cbtools.log.schema import SEPARATOR, default_registry, registry_from_definition

FAST = settings(max_examples=100, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
MANY = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

INTS = {"int8": (-2**7, 2**7 - 1), "uint8": (0, 255), "byte": (0, 255),
        "char": (0, 127),  # ROS 2 char is uint8; mcap_ros2 packs it as int8: 0..127 agree
        "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1), "int32": (-2**31, 2**31 - 1),
        "uint32": (0, 2**32 - 1), "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1)}
PRIMITIVES = sorted(INTS) + ["bool", "float32", "float64", "string"]

# strict ROS 2 names (mcap_ros2's parser takes exactly those)
packages = st.from_regex(r"[a-z][a-z0-9]{0,6}(_[a-z0-9]{1,4})?", fullmatch=True).map(
    lambda s: s + "_msgs")
type_names = st.from_regex(r"[A-Z][a-z0-9]{0,6}([A-Z][a-z0-9]{0,4})?", fullmatch=True)
field_names = st.from_regex(r"[a-z][a-z0-9]{0,6}(_[a-z0-9]{1,4})?", fullmatch=True).filter(
    lambda s: not keyword.iskeyword(s) and s != "to_dict")
texts = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
                max_size=12)


@st.composite
def schemas(draw, three_part: bool = False):
    """(root name, definition text, {type: [(base, array, length, name)]}, package).

    mcap_ros2 reads nested types as `Type` or `pkg/Type`; `three_part` adds `pkg/msg/Type`."""
    pkg = draw(packages)
    names = draw(st.lists(type_names, min_size=1, max_size=4, unique=True))
    types: dict[str, list] = {}
    for i in reversed(range(len(names))):  # a type uses only the ones after it: no cycles
        fields = []
        for fname in draw(st.lists(field_names, max_size=6, unique=True)):
            base = draw(st.sampled_from(PRIMITIVES + names[i + 1:] * 3))
            array = draw(st.sampled_from([None, None, "seq", "bounded", "fixed"]))
            length = draw(st.integers(1, 3)) if array == "fixed" else 0
            fields.append((base, array, length, fname))
        types[names[i]] = fields

    def text(t: str) -> str:
        lines = ["# generated", "int32 SOME_CONSTANT=7"]
        for base, array, length, fname in types[t]:
            token = base if base in PRIMITIVES else draw(st.sampled_from(
                [base, f"{pkg}/{base}"] + ([f"{pkg}/msg/{base}"] if three_part else [])))
            if base == "string" and draw(st.booleans()):
                token = "string<=20"
            token += {None: "", "seq": "[]", "bounded": "[<=10]", "fixed": f"[{length}]"}[array]
            lines.append(f"{token} {fname}  # a comment")
        return "\n".join(lines)

    root = names[0]
    parts = [text(root)] + [f"{SEPARATOR}\nMSG: {pkg}/{t}\n{text(t)}" for t in names[1:]]
    return f"{pkg}/msg/{root}", "\n".join(parts) + "\n", types, pkg


def _value(draw, base: str, types: dict):
    if base in types:
        return _message(draw, base, types)
    if base == "string":
        return draw(texts)
    if base == "bool":
        return draw(st.booleans())
    if base == "float32":
        return draw(st.floats(width=32, allow_nan=False))
    if base == "float64":
        return draw(st.floats(allow_nan=False))
    lo, hi = INTS[base]
    return draw(st.integers(lo, hi))


def _message(draw, t: str, types: dict) -> dict:
    out = {}
    for base, array, length, fname in types[t]:
        if array is None:
            out[fname] = _value(draw, base, types)
            continue
        n = length if array == "fixed" else draw(st.integers(0, 3 if array == "seq" else 10))
        items = [_value(draw, base, types) for _ in range(n)]
        out[fname] = bytes(items) if base in ("uint8", "byte") else items
    return out


def _plain(value):
    """A decoded message (ours or mcap_ros2's) as dicts, lists and Python scalars."""
    if isinstance(value, Message) or (hasattr(value, "__slots__")
                                      and not isinstance(value, (str, bytes))):
        return {k: _plain(getattr(value, k)) for k in value.__slots__}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@FAST
@given(st.data())
def test_round_trip_and_bytes_equal_mcap_ros2(data):
    name, text, types, _ = data.draw(schemas())
    msg = _message(data.draw, name.split("/")[-1], types)
    codec = Codec(name, registry_from_definition(name, text))
    encoded = codec.encode(msg)
    assert encoded == serialize_dynamic(name, text)[name](msg)
    decoded = codec.decode(encoded)
    assert _plain(decoded) == _plain(msg)
    assert _plain(generate_dynamic(name, text)[name](encoded)) == _plain(msg)
    big = codec.encode_big_endian(msg)
    assert len(big) == len(encoded) and big[:2] == b"\x00\x00"
    assert _plain(codec.decode(big)) == _plain(msg)
    assert _plain(generate_dynamic(name, text)[name](big)) == _plain(msg)


@FAST
@given(st.data())
def test_missing_fields_take_defaults(data):
    name, text, _, _ = data.draw(schemas())
    codec = Codec(name, registry_from_definition(name, text))
    assert codec.encode({}) == serialize_dynamic(name, text)[name](
        _plain(codec.decode(codec.encode({}))))


@FAST
@given(st.data())
def test_mutated_payloads_raise_only_bad_input(data):
    name, text, types, _ = data.draw(schemas(three_part=True))
    msg = _message(data.draw, name.split("/")[-1], types)
    codec = Codec(name, registry_from_definition(name, text))
    good = bytearray(codec.encode(msg))
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["flip", "cut", "grow", "count"]))
        if op == "flip" and len(good) > 4:
            i = data.draw(st.integers(4, len(good) - 1))
            good[i] ^= data.draw(st.integers(1, 255))
        elif op == "cut":
            del good[data.draw(st.integers(0, len(good))):]
        elif op == "grow":
            good += data.draw(st.binary(max_size=20))
        elif op == "count" and len(good) >= 8:
            i = data.draw(st.integers(4, len(good) - 4)) & ~3
            good[i:i + 4] = struct.pack("<I", data.draw(st.sampled_from(
                [0xFFFFFFFF, 0x7FFFFFFF, 100_001, 65536, len(good)])))
    try:
        codec.decode(bytes(good))
    except BadInput:
        pass


STANDARD = ["sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu", "tf2_msgs/msg/TFMessage",
            "sensor_msgs/msg/CameraInfo", "std_msgs/msg/String", "sensor_msgs/msg/Image"]


@MANY
@given(st.sampled_from(STANDARD), st.sampled_from([b"", b"\x00\x01\x00\x00", b"\x00\x00\x00\x00",
                                                  b"\x00\x01", b"\x00\x07\x00\x00"]),
       st.binary(max_size=200))
def test_random_bytes_raise_only_bad_input(type_name, head, body):
    codec = Codec(type_name, default_registry())
    try:
        codec.decode(head + body)
    except BadInput:
        pass
    try:
        codec.decode(memoryview(head + body))
    except BadInput:
        pass


TOKENS = ["int32", "float64", "string", "string<=5", "uint8[]", "float64[3]", "int8[<=2]",
          "pkg/Type", "Type", "pkg/msg/Type", "time", "duration", "Header", "x", "y", "=", " ",
          "\n", "#", "[", "]", "<=", "0", "-1", "1e9", "nan", "0x1f", "class", "__import__",
          "(", ")", ":", "'", "MSG:", SEPARATOR, "MSG: pkg/Type", "MSG: pkg/Other", "\t",
          "ÿ", "9" * 12, "Other other", "pkg/Other[] o", "Type t"]


@MANY
@given(st.lists(st.sampled_from(TOKENS), max_size=40).map("".join) | st.text(max_size=200),
       st.sampled_from(["pkg/msg/Type", "pkg/Type", "pkg/action/Type_Goal"]))
def test_random_definitions_raise_only_bad_input(text, name):
    try:
        parse_msg(name, text)
    except BadInput:
        pass
    try:
        reg = registry_from_definition(name, text)
        codec = Codec(name, reg)
        codec.decode(codec.encode({}))
    except BadInput:
        pass


@MANY
@given(st.text(max_size=60) | st.binary(max_size=60).map(lambda b: b.decode("latin-1")))
def test_random_type_names_raise_only_bad_input(name):
    try:
        codec = Codec(name, registry_from_definition(name, "string data"))
    except BadInput:
        return
    assert codec.decode(codec.encode({"data": "x"})).data == "x"
