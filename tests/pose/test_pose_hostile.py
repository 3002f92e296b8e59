"""Hostile input to the pose stages (issue 8): broken messages, flag values, oversized work,
crafted folders. Each is refused with exit 2 and one sentence naming the file/topic/field
(and the time, for a message), no traceback, and no output or .partial left behind."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from PIL import Image

from cbtools.errors import BadInput
from cbtools.log import LogReader, LogWriter
from cbtools.pose import constants as C

from cbtest import FIXTURES, run_cli

ANNOTATE_IN = FIXTURES / "annotate" / "input.mcap"   # excavator, raw rgb8, 8 frames of 64 px
OCCLUDE_IN = FIXTURES / "occlude" / "input.mcap"     # kuka-bucket, png, 16 frames of 64 px


def one_line(res) -> str:
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and len(lines) == 1, res.stderr
    return lines[0]


def assert_nothing_written(out) -> None:
    assert not out.exists() and not out.with_name(out.name + ".partial").exists()


def rewrite(src, dst, topic: str, fn) -> int:
    """Copy a log with fn applied to every message dict on topic; the first one's log time."""
    first = None
    with LogReader(src) as r, LogWriter(dst) as w:
        for m in r.messages():
            d = m.msg.to_dict()
            if m.topic == topic:
                first = m.log_time_ns if first is None else first
                d = fn(d)
            w.write(m.topic, m.schema, d, log_time_ns=m.log_time_ns)
        for a in r.attachments():
            w.attach(a.name, a.data, a.media_type, a.log_time_ns)
    assert first is not None, topic
    return first


# -- message mutations ---------------------------------------------------------------------
def _set(**kw):
    def fn(d):
        for k, v in kw.items():
            d[k] = v
        return d
    return fn


def _k_zero(d):
    d["k"], d["p"] = np.zeros(9), np.zeros(12)
    return d


def _fx_zero(d):
    d["k"][0] = d["p"][0] = 0.0
    return d


def _k_nan(d):
    d["k"][4] = np.nan
    return d


def _p_nan(d):
    d["p"][2] = np.nan
    return d


def _tf(i, part, value):
    def fn(d):
        d["transforms"][i]["transform"][part] = value
        return d
    return fn


def _tf_drop(child):
    def fn(d):
        d["transforms"] = [t for t in d["transforms"] if t["child_frame_id"] != child]
        return d
    return fn


def _tf_no_parent(child):
    def fn(d):
        for t in d["transforms"]:
            if t["child_frame_id"] == child:
                t["header"]["frame_id"] = ""
        return d
    return fn


NAN_XYZ = {"x": math.nan, "y": 0.0, "z": 0.0}
NAN_Q = {"x": 0.0, "y": 0.0, "z": math.nan, "w": 1.0}
ZERO_Q = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}


def _step_wrong(d):
    d["step"] = d["step"] + 2
    return d


def _data_short(d):
    d["data"] = bytes(d["data"])[:-7]
    return d


def _narrower(d):  # a consistent 32-px-wide image: disagrees with the camera, not its data
    h, step = d["height"], d["step"]
    rows = np.frombuffer(bytes(d["data"]), np.uint8).reshape(h, step)[:, :step // 2]
    d["width"], d["step"], d["data"] = d["width"] // 2, step // 2, rows.tobytes()
    return d


CAMERA_CASES = [
    ("k-zero", C.TOPIC_CAMERA_INFO, _k_zero, "k is all zero"),
    ("fx-zero", C.TOPIC_CAMERA_INFO, _fx_zero, "fx=0"),
    ("k-nan", C.TOPIC_CAMERA_INFO, _k_nan, "k has non-finite values"),
    ("p-nan", C.TOPIC_CAMERA_INFO, _p_nan, "p has non-finite values"),
    ("width-0", C.TOPIC_CAMERA_INFO, _set(width=0), "width x height is 0x64"),
    ("height-0", C.TOPIC_CAMERA_INFO, _set(height=0), "width x height is 64x0"),
]
TF_CASES = [
    ("tf-nan-translation", C.TOPIC_TF, _tf(0, "translation", NAN_XYZ), "translation (nan, 0, 0) is not finite"),
    ("tf-nan-rotation", C.TOPIC_TF, _tf(1, "rotation", NAN_Q), "rotation quaternion"),
    ("tf-zero-quaternion", C.TOPIC_TF, _tf(1, "rotation", ZERO_Q), "has norm 0"),
    ("tf-no-optical-frame", C.TOPIC_TF, _tf_drop("camera_optical"), "frame 'camera_optical' is not in the TF tree"),
    ("tf-no-parent", C.TOPIC_TF, _tf_no_parent("camera_link"), "('camera_link') has no parent frame"),
]


@pytest.mark.parametrize("name, topic, fn, expect",
                         CAMERA_CASES + TF_CASES + [
                             ("tf-chain-broken", C.TOPIC_TF, _tf_drop("excavator/boom"),
                              "'cabin' to 'excavator/boom' (a transform is missing)"),
                             ("depth-step", C.TOPIC_DEPTH, _step_wrong, "step 130 has height x step"),
                             ("depth-short", C.TOPIC_DEPTH, _data_short, "data has 8,185 bytes"),
                             ("depth-encoding", C.TOPIC_DEPTH, _set(encoding="32FC1"),
                              "encoding '32FC1' is not supported here; expected 16UC1"),
                             ("depth-step-too-small", C.TOPIC_DEPTH, _set(step=64),
                              "step 64 is less than width 64 x 2 bytes"),
                             ("depth-vs-camera", C.TOPIC_DEPTH, _narrower,
                              "the image is 32x64 px but /camera/camera_info is 64x64"),
                             ("segmentation-encoding", C.TOPIC_SEGMENTATION, _set(encoding="rgb8", step=192),
                              "encoding 'rgb8' is not supported here"),
                         ], ids=lambda v: v if isinstance(v, str) and "-" in v else "")
def test_annotate_refuses_broken_messages(tmp_path, name, topic, fn, expect):
    src = tmp_path / "in.mcap"
    t = rewrite(ANNOTATE_IN, src, topic, fn)
    out = tmp_path / "out.mcap"
    line = one_line(run_cli("annotate", src, "-o", out))
    assert f"{src}: {topic} at {t} ns: " in line and expect in line, line
    assert_nothing_written(out)


def _png_truncated(d):
    d["data"] = bytes(d["data"])[:60]
    return d


def _seg_narrower(d):
    return _narrower(d)


@pytest.mark.parametrize("name, topic, fn, expect", CAMERA_CASES + TF_CASES + [
    ("tf-chain-broken", C.TOPIC_TF, _tf_drop("kr120/link_2"), "(a transform is missing)"),
    ("png-truncated", C.TOPIC_IMAGE_COMPRESSED, _png_truncated, "the data does not decode"),
    ("png-not-an-image", C.TOPIC_IMAGE_COMPRESSED, _set(data=b"GIF89a not a png"), "is not a PNG or JPEG image"),
    ("segmentation-vs-image", C.TOPIC_SEGMENTATION, _seg_narrower,
     "the image is 32x64 px but /camera/image_raw/compressed is 64x64"),
    ("segmentation-short", C.TOPIC_SEGMENTATION, _data_short, "data has"),
], ids=lambda v: v if isinstance(v, str) and "-" in v else "")
def test_occlude_refuses_broken_messages(tmp_path, name, topic, fn, expect):
    src = tmp_path / "in.mcap"
    rewrite(OCCLUDE_IN, src, topic, fn)
    out = tmp_path / "out.mcap"
    line = one_line(run_cli("occlude", src, "-o", out))
    # occlude reads TF, camera info and segmentation only at the covered points (10-16)
    assert f"{src}: {topic} at " in line and " ns: " in line and expect in line, line
    assert_nothing_written(out)


def test_labels_that_do_not_line_up(tmp_path):
    src = tmp_path / "in.mcap"
    rewrite(ANNOTATE_IN, src, C.TOPIC_LABELS, lambda d: {**d, "parts": d["parts"][:3]})
    out = tmp_path / "out.mcap"
    line = one_line(run_cli("annotate", src, "-o", out))
    assert C.TOPIC_LABELS in line and "ids, names and parts have 11, 11 and 3 entries" in line
    assert_nothing_written(out)


def test_messages_and_tf_adapters_directly():
    """The decoding adapters themselves (what every consumer goes through)."""
    from cbtools.pose import messages as M
    from cbtools.pose.tftree import TfTree, transform_to_matrix

    with pytest.raises(BadInput, match=r"^here: translation \(inf, 0, 0\) is not finite$"):
        transform_to_matrix({"translation": {"x": math.inf, "y": 0, "z": 0},
                             "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "here")
    with pytest.raises(BadInput, match="has norm 2"):
        transform_to_matrix({"translation": {"x": 0, "y": 0, "z": 0},
                             "rotation": {"x": 0, "y": 0, "z": 0, "w": 2}}, "here")
    tree = TfTree("f.mcap: /tf at 5 ns")
    with pytest.raises(BadInput, match="f.mcap: /tf at 5 ns: frame 'a' is not in the TF tree"):
        tree.lookup("a", "b")

    class Img:
        def __init__(self, **kw):
            self.__dict__.update(kw)

    good = Img(height=2, width=3, encoding="16UC1", is_bigendian=0, step=6, data=bytes(12))
    assert M.decode_image(good, "x").shape == (2, 3)
    for kw, msg in ((dict(width=0), "a 0x2 px image"), (dict(step=8), "data has 12 bytes"),
                    (dict(encoding="yuv422"), "encoding 'yuv422' is not supported"),
                    (dict(height=C.MAX_IMAGE_SIDE + 1), "MAX_IMAGE_SIDE")):
        with pytest.raises(BadInput, match=msg):
            M.decode_image(Img(**{**good.__dict__, **kw}), "x")
    big = Img(height=10_000, width=10_000, encoding="mono8", is_bigendian=0, step=10_000, data=b"")
    with pytest.raises(BadInput, match="MAX_IMAGE_PIXELS"):
        M.decode_image(big, "x")


def test_compressed_image_bomb_is_refused_before_decoding():
    """A PNG whose header claims 20000x20000 px is refused from the header alone."""
    from cbtools.pose import messages as M

    class Msg:
        format, data = "png", _bomb_png(20000, 20000)
    with pytest.raises(BadInput, match="20000x20000 px"):
        M.decode_image(Msg(), "x")


# -- flag values -----------------------------------------------------------------------------
@pytest.mark.parametrize("flag, value, expect", [
    ("--vfov", "0", "--vfov 0.0"),
    ("--vfov", "180", "--vfov 180.0"),
    ("--vfov", "-30", "--vfov -30.0"),
    ("--size", "0", "--size 0"),
    ("--size", "100000", "--size 100000"),
    ("--workers", "100000", "--workers 100000"),
    ("--triggers", "0", "--triggers 0"),
    ("--joint-rate", "0", "--joint-rate 0.0"),
    ("--imu-rate", "-5", "--imu-rate -5.0"),
    ("--mag-disturbance", "1", "--mag-disturbance 1.0"),
    ("--dropout-duration", "0", "--dropout-duration 0.0"),
])
def test_collect_flag_out_of_range(tmp_path, flag, value, expect):
    out = tmp_path / "x.mcap"
    args = ["--frames", "2"] + (["--size", "16"] if flag != "--size" else []) + [flag, value]
    line = one_line(run_cli("collect-excavator", *args, "-o", out))
    assert expect in line and "must be" in line, line
    assert_nothing_written(out)


@pytest.mark.parametrize("flag", ["--vfov", "--joint-rate", "--imu-rate", "--gyro-noise",
                                  "--heading-recover-tau", "--dropout-rate"])
@pytest.mark.parametrize("value", ["nan", "inf"])
def test_collect_flag_not_finite(tmp_path, flag, value):
    out = tmp_path / "x.mcap"
    line = one_line(run_cli("collect-excavator", flag, value, "--frames", "2", "-o", out))
    assert flag.lstrip("-").replace("-", "_") in line.replace("-", "_") and value in line, line
    assert_nothing_written(out)


def _numeric_fields(cls):
    import dataclasses
    import typing

    hints = typing.get_type_hints(cls)
    return [f.name for f in dataclasses.fields(cls) if hints[f.name] in (int, float)]


def _configs():
    from cbtools.pose.annotate.config import AnnotateConfig
    from cbtools.pose.collect.config import CollectConfig
    from cbtools.pose.imports.config import ImportConfig
    from cbtools.pose.occlude.config import OccludeConfig
    return [CollectConfig, AnnotateConfig, OccludeConfig, ImportConfig]


@pytest.mark.parametrize("cls", _configs(), ids=lambda c: c.__name__)
def test_every_numeric_config_field_refuses_nan_inf_and_negative(cls):
    """Systematically: each int/float field of each pose config, straight into __post_init__
    (no help from the generic type checks), refuses NaN, +-inf and a negative value (none of
    them means anything negative), naming the field's flag."""
    import dataclasses
    import typing

    hints = typing.get_type_hints(cls)
    names = _numeric_fields(cls)
    assert names
    for name in names:
        bad = [-1] if hints[name] is int else [math.nan, math.inf, -math.inf, -1.0]
        for value in bad:
            with pytest.raises((BadInput, ValueError)) as exc:
                cls(**{name: value})
            assert "--" + name.replace("_", "-") in str(exc.value), (name, value, exc.value)
    assert {f.name for f in dataclasses.fields(cls)} >= set(names)


def test_imu_params_refuse_nan():
    from cbtools.pose.collect.imu import ImuParams
    for name in ("rate_hz", "gyro_noise", "disturbance_duration", "dropout_duration", "heading_recover_tau"):
        with pytest.raises(ValueError, match=name):
            ImuParams(**{name: math.nan})


def test_bad_camera_pose_values(tmp_path):
    out = tmp_path / "x.mcap"
    line = one_line(run_cli("collect-excavator", "--camera-pose", "nan,0,3,0,0,0", "-o", out))
    assert "--camera-pose 'nan,0,3,0,0,0'" in line and "finite" in line
    line = one_line(run_cli("collect-excavator", "--camera-pose", "1e9,0,3,0,0,0", "-o", out))
    assert "more than 1000 m" in line
    assert_nothing_written(out)


# -- work bounded before it starts --------------------------------------------------------
def test_billion_frames_refused_before_planning(tmp_path):
    out = tmp_path / "x.mcap"
    res = run_cli("collect-excavator", "--frames", "1000000000", "-o", out)
    line = one_line(res)
    assert "--frames 1000000000 at --size 256" in line and "would write about" in line
    assert "TiB" in line and "64 GiB limit (MAX_OUTPUT_BYTES)" in line
    assert_nothing_written(out)


def test_stream_samples_bounded(tmp_path):
    out = tmp_path / "x.mcap"
    line = one_line(run_cli("collect-excavator", "--frames", "50000", "--size", "16", "-o", out))
    assert "encoder and IMU samples" in line and "MAX_STREAM_SAMPLES" in line
    assert_nothing_written(out)


def test_estimate_bounds_a_real_collection():
    """The estimate is an upper bound of what planning gives (simulated time, samples)."""
    from cbtools.pose.collect.collect import estimate_collection, plan_collection
    from cbtools.sim.camera import Pinhole
    from cbtools.sim.excavator import make_rig
    from cbtools.sim.excavator_tasks import MAX_CYCLE_S, make_cycle

    rig = make_rig("excavator")
    for s in range(30):
        assert make_cycle(rig.poses, np.random.default_rng(s))[0].duration <= MAX_CYCLE_S
    plan = plan_collection(rig, Pinhole(16, 16), 20, 4, ("stationary",), (), False, False, 0)
    est = estimate_collection(20, 4, 16, 16, 50.0, 100.0)
    assert est.runs == len(plan.runs) == 5 and plan.t_end <= est.sim_s


def test_occlude_points_bounded(tmp_path):
    out = tmp_path / "o.mcap"
    line = one_line(run_cli("occlude", OCCLUDE_IN, "--points", "1000000000", "-o", out))
    assert "--points 1000000000" in line and str(C.MAX_PROTOCOL_POINTS) in line
    assert_nothing_written(out)


# -- import-images: crafted folders ----------------------------------------------------------
def _record(name, w=8, h=8, **kw):
    rec = {"img_paths": name, "img_width": w, "img_height": h,
           "joint_self": [[1, 1, 2], [2, 2, 2], [3, 3, 1], [4, 4, 0]], "objpos": [2, 2],
           "scale_provided": 0.05}
    rec.update(kw)
    return rec


def _folder(tmp_path, images: dict, records=None, name="site"):
    folder = tmp_path / name
    folder.mkdir()
    for fname, data in images.items():
        if isinstance(data, np.ndarray):
            Image.fromarray(data).save(folder / fname)
        else:
            (folder / fname).write_bytes(data)
    recs = records if records is not None else [_record(n) for n in images]
    (folder / C.ATTACH_MPII).write_text(json.dumps(recs))
    return folder


GOOD = np.zeros((8, 8, 3), np.uint8)


def _png_bytes(arr=GOOD) -> bytes:
    import io
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG")
    return buf.getvalue()


@pytest.mark.parametrize("data, expect", [
    (b"this is a text file, not a picture\n", "is not a PNG or JPEG image"),
    (_png_bytes()[:40], "its PNG data is truncated or corrupt"),
    (_png_bytes()[:-15], "truncated or corrupt"),
    (b"GIF89a" + bytes(40), "is not a PNG or JPEG image"),
], ids=["text", "png-header-only", "png-truncated", "gif"])
def test_import_a_crafted_image(tmp_path, data, expect):
    folder = _folder(tmp_path, {"a.png": data})
    out = tmp_path / "o.mcap"
    line = one_line(run_cli("import-images", folder, "-o", out))
    assert "every image was skipped" in line and "a.png cannot be read as an image" in line, line
    assert expect in line, line
    assert_nothing_written(out)
    # next to a good image it is skipped, with one line saying why
    (folder / "b.png").write_bytes(_png_bytes())
    (folder / C.ATTACH_MPII).write_text(json.dumps([_record("a.png"), _record("b.png")]))
    res = run_cli("import-images", folder, "-o", out)
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("import-images: skipped a.png: ") and expect in lines[0]


def test_import_refuses_a_decompression_bomb_from_its_header(tmp_path):
    folder = _folder(tmp_path, {"a.png": _bomb_png(30000, 30000)})
    line = one_line(run_cli("import-images", folder, "-o", tmp_path / "o.mcap"))
    assert "30000x30000 px" in line and "MAX_IMAGE_PIXELS" in line


def _bomb_png(w, h) -> bytes:
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) \
        + chunk(b"IDAT", zlib.compress(b"\x00" * 1000)) + chunk(b"IEND", b"")


def test_import_does_not_follow_links_out_of_the_folder(tmp_path):
    secret = tmp_path / "elsewhere.png"
    secret.write_bytes(_png_bytes())
    folder = _folder(tmp_path, {"b.png": _png_bytes()}, [_record("b.png"), _record("a.png")])
    os.symlink(secret, folder / "a.png")
    os.symlink(folder / "b.png", folder / "c.png")        # inside the folder: fine (no record)
    out = tmp_path / "o.mcap"
    res = run_cli("import-images", folder, "-o", out)
    assert res.returncode == 0, res.stderr
    err = res.stderr
    assert "skipped a.png: is a symbolic link to a file outside the folder; not read" in err
    assert "skipped c.png: has no annotation record" in err and "Traceback" not in err
    with LogReader(out) as r:
        assert [m.msg.image_name for m in r.messages(C.TOPIC_CAPTURE)] == ["b.png"]
    # the default annotation file linked from outside is refused; passed by name it is read
    ann = tmp_path / "ann.json"
    ann.write_text(json.dumps([_record("b.png")]))
    (folder / C.ATTACH_MPII).unlink()
    os.symlink(ann, folder / C.ATTACH_MPII)
    line = one_line(run_cli("import-images", folder, "-o", tmp_path / "o2.mcap"))
    assert "is a symbolic link to" in line and "--annotations" in line
    assert_nothing_written(tmp_path / "o2.mcap")
    res = run_cli("import-images", folder, "--annotations", ann, "-o", tmp_path / "o3.mcap")
    assert res.returncode == 0, res.stderr


def test_import_fifo_and_broken_link_are_not_read(tmp_path):
    folder = _folder(tmp_path, {"b.png": _png_bytes()}, [_record("b.png")])
    os.mkfifo(folder / "pipe.png")
    os.symlink(tmp_path / "nowhere.png", folder / "gone.png")
    res = run_cli("import-images", folder, "-o", tmp_path / "o.mcap")
    assert res.returncode == 0, res.stderr
    assert "skipped gone.png: is a broken symbolic link" in res.stderr
    assert "skipped pipe.png: is not a regular file" in res.stderr


BASE = _record("a.png")


@pytest.mark.parametrize("rec, expect", [
    ({**BASE, "img_paths": 7}, "img_paths is 7; expected an image file name"),
    ({**BASE, "joint_self": [[1, 1, 2], [2, 2, 2], [3, 3, 1], ["x", 4, 2]]}, "bucket_tip is ['x', 4, 2]"),
    ({**BASE, "joint_self": [[1, 1, 2], [2, 2, 2], [3, 3, 1.5], [4, 4, 2]]}, "stick_bucket has 1.5"),
    ({**BASE, "joint_self": [[1, 1, 2], [2, 2, 2], [3, 3, 1], [math.nan, 4, 2]]}, "are not finite"),
    ({**BASE, "objpos": [math.nan, 1]}, "objpos is [nan, 1]"),
    ({**BASE, "objpos": "middle"}, "objpos is 'middle'"),
    ({**BASE, "scale_provided": math.inf}, "scale_provided is inf"),
    ({**BASE, "scale_provided": "big"}, "scale_provided is 'big'"),
    ({**BASE, "img_width": "wide"}, "img_width is 'wide'"),
    ({**BASE, "img_height": -8}, "img_height is -8"),
    ({**BASE, "bbox": ["a", 0, 1, 1]}, "bbox is ['a', 0, 1, 1]"),
    ({**BASE, "stamp_ns": -5}, "stamp_ns is -5"),
    ({**BASE, "stamp_ns": "soon"}, "stamp_ns is 'soon'"),
    ({**BASE, "run": 1.5}, "run is 1.5"),
    ({**BASE, "camPose": [1, 2]}, "camPose is [1, 2]"),
    ({**BASE, "isValidation": "yes"}, "isValidation is 'yes'"),
    ({k: v for k, v in BASE.items() if k != "objpos"}, "lacks 'objpos'"),
])
def test_import_annotation_with_wrong_types(tmp_path, rec, expect):
    folder = _folder(tmp_path, {"a.png": _png_bytes()}, [rec])
    out = tmp_path / "o.mcap"
    line = one_line(run_cli("import-images", folder, "-o", out))
    assert f"{C.ATTACH_MPII}: record 0" in line and expect in line, line
    assert_nothing_written(out)


@pytest.mark.parametrize("text, expect", [
    ("[" * 100000 + "]" * 100000, "not valid JSON"),
    ("[" + "9" * 5000 + "]", "not valid JSON"),
    (b"\xff\xfe\x00garbage", "not UTF-8 text"),
])
def test_import_annotation_file_garbage(tmp_path, text, expect):
    folder = _folder(tmp_path, {"a.png": _png_bytes()})
    p = folder / C.ATTACH_MPII
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    line = one_line(run_cli("import-images", folder, "-o", tmp_path / "o.mcap"))
    assert expect in line


HEADER = "t,imu,qx,qy,qz,qw,wx,wy,wz,ax,ay,az\n"


@pytest.mark.parametrize("content, expect", [
    (b"\x00\x01\x02\xff\xfe binary", "is not UTF-8 text"),
    (HEADER + "1.0,boom,0,0,0,1,0.1,0,0\n", "line 2: 9 fields, expected 12"),
    (HEADER + "1.0,boom,0,0,0,1,0.1,0,0,0,0,9.8,7\n", "line 2: 13 fields"),
    (HEADER + "1.0,boom,0,0,0,1,nan,0,0,0,0,9.8\n", "line 2: wx is nan, expected a finite number"),
    (HEADER + "1.0,boom,0,0,0,1,abc,0,0,0,0,9.8\n", "line 2: wx is abc, expected a number"),
    (HEADER + "-1.0,boom,0,0,0,1,0,0,0,0,0,9.8\n", "line 2: t is -1 s"),
    (HEADER + "1e300,boom,0,0,0,1,0,0,0,0,0,9.8\n", "line 2: t is 1e+300 s"),
    (HEADER + "1.0,boom,0,0,0,0,0,0,0,0,0,9.8\n", "line 2: the quaternion (qx, qy, qz, qw) has norm 0"),
    (HEADER + "1.0,arm,0,0,0,1,0,0,0,0,0,9.8\n", "line 2: imu arm is not one of"),
    (HEADER + "1.0,boom,0,0,0,1,0,0,0,0,0,9.8\n1.5,bo\x00om,0,0,0,1,0,0,0,0,0,9.8\n", "line 3"),
    ("t,imu\n", "lacks column(s) qx"),
    ("", "lacks column(s) t, imu"),
])
def test_import_imu_csv_garbage(tmp_path, content, expect):
    folder = _folder(tmp_path, {"a.png": _png_bytes()})
    csv_path = tmp_path / "imu.csv"
    csv_path.write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "o.mcap"
    line = one_line(run_cli("import-images", folder, "--imu-csv", csv_path, "-o", out))
    assert str(csv_path) in line and expect in line, line
    assert_nothing_written(out)


def test_import_a_header_only_imu_csv_is_fine(tmp_path):
    folder = _folder(tmp_path, {"a.png": _png_bytes()})
    csv_path = tmp_path / "imu.csv"
    csv_path.write_text(HEADER)
    from cbtools.stage import run_stage
    assert run_stage("import-images", [folder], tmp_path / "o.mcap", {"imu_csv": str(csv_path)}) == \
        {"images": 1, "skipped": 0, "imu": 0}


def test_import_limits(tmp_path, monkeypatch):
    """Too many files / too many bytes / one file too big: refused before anything is decoded."""
    from cbtools.pose.imports import importer
    from cbtools.stage import run_stage

    folder = _folder(tmp_path, {"a.png": _png_bytes(), "b.png": _png_bytes()})
    monkeypatch.setattr(C, "MAX_IMPORT_IMAGES", 1)
    with pytest.raises(BadInput, match=r"more than 1 image files, the limit \(MAX_IMPORT_IMAGES\)"):
        run_stage("import-images", [folder], tmp_path / "o.mcap", {})
    monkeypatch.setattr(C, "MAX_IMPORT_IMAGES", 10)
    monkeypatch.setattr(C, "MAX_OUTPUT_BYTES", 100)
    with pytest.raises(BadInput, match=r"MAX_OUTPUT_BYTES"):
        run_stage("import-images", [folder], tmp_path / "o.mcap", {})
    monkeypatch.setattr(C, "MAX_OUTPUT_BYTES", 1 << 30)
    monkeypatch.setattr(C, "MAX_IMAGE_FILE_BYTES", 10)
    with pytest.raises(BadInput, match=r"a.png is .* more than the 10 bytes limit"):
        run_stage("import-images", [folder], tmp_path / "o.mcap", {})
    assert importer.C is C and not (tmp_path / "o.mcap").exists()


def test_import_fps_range():
    from cbtools.pose.imports.config import ImportConfig
    for fps in (0.0, 1e-9, 1e12, math.nan):
        with pytest.raises(BadInput, match="--fps"):
            ImportConfig(fps=fps)
