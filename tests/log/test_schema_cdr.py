"""Schema registry and generated CDR codecs, cross-checked against mcap_ros2 byte for byte."""

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from cbtools.errors import BadInput
from cbtools.log.cdr import Codec
from cbtools.log.msgdef import parse_msg
from cbtools.log.schema import SEPARATOR, default_registry, registry_from_definition

REG = default_registry()

SAMPLES = {
    "sensor_msgs/msg/JointState": {
        "header": {"stamp": {"sec": 3, "nanosec": 7}, "frame_id": "base"},
        "name": ["a", "bb", "ccc"], "position": [1.0, 2.0, 3.5], "velocity": [],
        "effort": [0.5, 0.25, 1.0]},
    "geometry_msgs/msg/PoseStamped": {
        "header": {"stamp": {"sec": 1, "nanosec": 2}, "frame_id": "world"},
        "pose": {"position": {"x": 1.0, "y": 2.0, "z": 3.0},
                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}},
    "tf2_msgs/msg/TFMessage": {"transforms": [
        {"header": {"stamp": {"sec": 0, "nanosec": 5}, "frame_id": "a"}, "child_frame_id": "b",
         "transform": {"translation": {"x": 1.0, "y": 0.0, "z": 0.0},
                       "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}] * 3},
    "sensor_msgs/msg/Imu": {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "imu"},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        "orientation_covariance": [0.0] * 9,
        "angular_velocity": {"x": 0.1, "y": 0.2, "z": 0.3},
        "angular_velocity_covariance": [1.0] * 9,
        "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.8},
        "linear_acceleration_covariance": [2.0] * 9},
    "sensor_msgs/msg/CameraInfo": {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "cam"}, "height": 4,
        "width": 5, "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": [1.0] * 9,
        "r": [1.0] * 9, "p": [1.0] * 12, "binning_x": 0, "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}},
    "sensor_msgs/msg/Image": {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "cam"}, "height": 2,
        "width": 2, "encoding": "rgb8", "is_bigendian": 0, "step": 6, "data": bytes(range(12))},
    "std_msgs/msg/String": {"data": "héllo"},
}


@pytest.mark.parametrize("type_name", sorted(SAMPLES))
def test_encoding_matches_mcap_ros2(type_name):
    msg = SAMPLES[type_name]
    text = REG.definition_text(type_name)
    theirs = serialize_dynamic(type_name, text)[type_name](msg)
    assert Codec(type_name, REG).encode(msg) == theirs


@pytest.mark.parametrize("type_name", sorted(SAMPLES))
def test_decoding_matches_mcap_ros2(type_name):
    msg = SAMPLES[type_name]
    text = REG.definition_text(type_name)
    data = serialize_dynamic(type_name, text)[type_name](msg)
    ref = generate_dynamic(type_name, text)[type_name](data)
    mine = Codec(type_name, registry_from_definition(type_name, text)).decode(data)

    def same(a, b):
        if hasattr(b, "__slots__") and not isinstance(b, (bytes, str)):
            for name in b.__slots__:
                same(getattr(a, name), getattr(b, name))
        elif isinstance(b, list):
            assert len(a) == len(b)
            for x, y in zip(a, b):
                same(x, y)
        else:
            assert np.all(np.asarray(a) == np.asarray(b)), (a, b)

    same(mine, ref)


def test_numpy_arrays_and_missing_fields_encode_like_lists_and_defaults():
    codec = Codec("sensor_msgs/msg/JointState", REG)
    full = SAMPLES["sensor_msgs/msg/JointState"]
    as_numpy = {**full, "position": np.array(full["position"]), "effort": np.array(full["effort"])}
    assert codec.encode(as_numpy) == codec.encode(full)
    quat = Codec("geometry_msgs/msg/Quaternion", REG)
    assert quat.decode(quat.encode({})).w == 1.0  # the .msg default


def test_definition_text_appends_each_dependency_once():
    text = REG.definition_text("tf2_msgs/msg/TFMessage")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: geometry_msgs/TransformStamped", "MSG: std_msgs/Header",
                       "MSG: builtin_interfaces/Time", "MSG: geometry_msgs/Transform",
                       "MSG: geometry_msgs/Vector3", "MSG: geometry_msgs/Quaternion"]
    assert text.count(SEPARATOR) == len(headers)


def test_parse_handles_constants_bounds_and_fixed_arrays():
    t = parse_msg("pkg/msg/T", "uint8 A=1\nstring<=5 s\nfloat64[3] v\nint32[<=4] b # c\nPoint p")
    assert [(f.name, f.type, f.array, f.length) for f in t.fields] == [
        ("s", "string", None, 0), ("v", "float64", "fixed", 3), ("b", "int32", "seq", 0),
        ("p", "pkg/msg/Point", None, 0)]


def test_unknown_type_is_bad_input():
    with pytest.raises(BadInput, match="unknown message type 'nope_msgs/msg/X'"):
        REG.get("nope_msgs/X")


def test_fixed_array_length_is_checked():
    with pytest.raises(BadInput, match="expected 9 elements"):
        Codec("sensor_msgs/msg/Imu", REG).encode({"orientation_covariance": [0.0] * 3})
