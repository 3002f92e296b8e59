"""Message dicts of the pose logs (ROS 2 standard types and cbtools_msgs), and image decoding."""

from __future__ import annotations

import io

import numpy as np

from cbtools.errors import BadInput
from cbtools.pose import constants as C
from cbtools.pose.tftree import matrix_to_transform

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF = "tf2_msgs/msg/TFMessage"
IMU = "sensor_msgs/msg/Imu"
JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"
CAPTURE = "cbtools_msgs/msg/Capture"
LABELS = "cbtools_msgs/msg/SegmentationLabels"
KP2D = "cbtools_msgs/msg/Keypoints2D"
KP3D = "cbtools_msgs/msg/Keypoints3D"
OCCLUSION = "cbtools_msgs/msg/OcclusionEvent"


def stamp(t_ns: int) -> dict:
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def header(t_ns: int, frame: str) -> dict:
    return {"stamp": stamp(t_ns), "frame_id": frame}


def rgb_message(rgb: np.ndarray, t_ns: int, fmt: str = "raw") -> tuple[str, str, dict]:
    """(topic, type, msg) of an RGB image: raw rgb8 Image, or png/jpeg CompressedImage."""
    h = header(t_ns, C.CAMERA_OPTICAL_FRAME)
    if fmt == "raw":
        return C.TOPIC_IMAGE, IMAGE, {"header": h, "height": rgb.shape[0], "width": rgb.shape[1],
                                      "encoding": "rgb8", "step": 3 * rgb.shape[1],
                                      "data": np.ascontiguousarray(rgb).reshape(-1)}
    return C.TOPIC_IMAGE_COMPRESSED, COMPRESSED, {"header": h, "format": fmt,
                                                  "data": encode_image(rgb, fmt)}


def encode_image(rgb: np.ndarray, fmt: str) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    if fmt == "png":
        Image.fromarray(rgb).save(buf, format="PNG", compress_level=1)
    else:
        Image.fromarray(rgb).save(buf, format="JPEG", quality=92)
    return buf.getvalue()


def depth_message(depth_m: np.ndarray, t_ns: int) -> dict:
    """16UC1 depth in mm (REP 118), 0 = no return."""
    mm = np.clip(np.round(depth_m * 1000.0), 0, 65535).astype("<u2")
    return {"header": header(t_ns, C.CAMERA_OPTICAL_FRAME), "height": mm.shape[0],
            "width": mm.shape[1], "encoding": "16UC1", "step": 2 * mm.shape[1],
            "data": mm.reshape(-1).view(np.uint8)}


def labels_message(labels: np.ndarray, t_ns: int) -> dict:
    return {"header": header(t_ns, C.CAMERA_OPTICAL_FRAME), "height": labels.shape[0],
            "width": labels.shape[1], "encoding": "mono8", "step": labels.shape[1],
            "data": np.ascontiguousarray(labels, dtype=np.uint8).reshape(-1)}


BYTES_PER_PIXEL = {"rgb8": 3, "bgr8": 3, "mono8": 1, "8UC1": 1, "16UC1": 2, "mono16": 2}
"""The raw image encodings the pose stages decode, with their bytes per pixel."""
RGB_ENCODINGS = ("rgb8", "bgr8")
DEPTH_ENCODINGS = ("16UC1", "mono16")
LABEL_ENCODINGS = ("mono8", "8UC1")


def where(path, topic: str, t_ns: int) -> str:
    """'lab.mcap: /camera/camera_info at 1500000000 ns': the start of a message's BadInput."""
    return f"{path}: {topic} at {int(t_ns)} ns"


def decode_raw(reader, channel, message):
    """One raw (channel, mcap message) pair decoded; BadInput when its bytes are damaged."""
    codec = reader.codec(channel.id)
    try:
        return codec.decode(message.data)
    except Exception as exc:  # noqa: BLE001 - any decode failure is bad data
        raise BadInput(f"{where(reader.path, channel.topic, message.log_time)}: the message "
                       f"does not decode as {codec.type_name} ({exc})") from None


def _image_errors() -> tuple[type[BaseException], ...]:
    """What PIL (and the codecs under it) raise for data that is not a whole image."""
    import struct
    import zlib

    return (OSError, ValueError, SyntaxError, EOFError, IndexError, KeyError, TypeError,
            struct.error, zlib.error)


def check_pixels(width: int, height: int, where: str) -> None:
    """BadInput unless the size is at least 1x1 and within MAX_IMAGE_SIDE / MAX_IMAGE_PIXELS."""
    if not (1 <= width <= C.MAX_IMAGE_SIDE and 1 <= height <= C.MAX_IMAGE_SIDE):
        raise BadInput(f"{where}: a {width}x{height} px image; width and height must be 1.."
                       f"{C.MAX_IMAGE_SIDE} px (MAX_IMAGE_SIDE)")
    if width * height > C.MAX_IMAGE_PIXELS:
        raise BadInput(f"{where}: a {width}x{height} px image has {width * height:,} pixels, more "
                       f"than the {C.MAX_IMAGE_PIXELS:,} limit (MAX_IMAGE_PIXELS)")


IMAGE_MAGIC = {"PNG": b"\x89PNG\r\n\x1a\n", "JPEG": b"\xff\xd8\xff"}
"""How png and jpeg files start."""


class ImageError(ValueError):
    """Bytes that are not a whole image of the expected formats (the reason, one phrase)."""


def read_image(data: bytes, formats=("PNG", "JPEG")):
    """A decoded PIL image of png/jpeg bytes; its size is checked from the header before it
    is decoded (MAX_IMAGE_SIDE, MAX_IMAGE_PIXELS: no decompression bombs). ImageError says
    why the bytes are not a whole image of those formats."""
    import warnings

    from PIL import Image

    pil_limit = Image.MAX_IMAGE_PIXELS
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            Image.MAX_IMAGE_PIXELS = None  # ours below, with the size in the message
            try:
                im = Image.open(io.BytesIO(data), formats=list(formats))
            finally:
                Image.MAX_IMAGE_PIXELS = pil_limit
            w, h = im.size
            if not (1 <= w <= C.MAX_IMAGE_SIDE and 1 <= h <= C.MAX_IMAGE_SIDE) or \
                    w * h > C.MAX_IMAGE_PIXELS:
                raise ImageError(f"its header says {w}x{h} px, beyond the {C.MAX_IMAGE_SIDE} px "
                                 f"side (MAX_IMAGE_SIDE) or {C.MAX_IMAGE_PIXELS:,} pixel "
                                 "(MAX_IMAGE_PIXELS) limits")
            im.verify()  # the file's structure: chunk CRCs, a closing IEND (png)
            im = Image.open(io.BytesIO(data), formats=[im.format])
            im.load()
        return im
    except ImageError:
        raise
    except Image.DecompressionBombError:
        raise ImageError(f"it has more than the {C.MAX_IMAGE_PIXELS:,} pixels a pose stage "
                         "decodes (MAX_IMAGE_PIXELS)") from None
    except Image.UnidentifiedImageError:
        kind = next((k for k, magic in IMAGE_MAGIC.items() if data.startswith(magic)), None)
        if kind is not None and kind in formats:
            raise ImageError(f"its {kind} data is truncated or corrupt") from None
        raise ImageError(f"it is not a {' or '.join(formats)} image") from None
    except _image_errors() as exc:
        raise ImageError(f"the image data is truncated or corrupt ({exc})") from None


def open_image(data: bytes, where: str, formats=("PNG", "JPEG")):
    """read_image, with a BadInput starting with ``where`` instead of an ImageError."""
    try:
        return read_image(data, formats)
    except ImageError as exc:
        raise BadInput(f"{where}: the data does not decode: {exc}") from None


def decode_image(msg, where: str = "image", encodings: tuple[str, ...] | None = None) -> np.ndarray:
    """sensor_msgs Image (rgb8, bgr8, mono8, 16UC1) or CompressedImage (png, jpeg) -> numpy.

    ``where`` starts every BadInput: a size that disagrees with the data (width * height *
    bytes per pixel, step), an unsupported encoding (or one not in ``encodings``), data that
    does not decode, a size over MAX_IMAGE_PIXELS.
    """
    if hasattr(msg, "format") and not hasattr(msg, "encoding"):
        data = bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data.tobytes()
        return np.asarray(open_image(data, where).convert("RGB"))
    enc = str(msg.encoding)
    allowed = tuple(encodings) if encodings is not None else tuple(BYTES_PER_PIXEL)
    if enc not in allowed:
        raise BadInput(f"{where}: image encoding '{enc}' is not supported here; expected "
                       f"{' or '.join(allowed)}")
    bpp = BYTES_PER_PIXEL[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    check_pixels(w, h, where)
    if step < w * bpp:
        raise BadInput(f"{where}: step {step} is less than width {w} x {bpp} bytes per {enc} pixel")
    data = np.frombuffer(bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data.tobytes(),
                         dtype=np.uint8)
    if len(data) != step * h:
        raise BadInput(f"{where}: data has {len(data):,} bytes, but a {w}x{h} {enc} image with "
                       f"step {step} has height x step = {step * h:,}")
    rows = data.reshape(h, step)[:, :w * bpp]
    if enc in ("rgb8", "bgr8"):
        img = rows.reshape(h, w, 3)
        return img[:, :, ::-1] if enc == "bgr8" else img
    if bpp == 1:
        return rows
    return np.ascontiguousarray(rows).view(">u2" if getattr(msg, "is_bigendian", 0) else "<u2")


def check_image_size(img: np.ndarray, width: int, height: int, where: str, other: str) -> None:
    """BadInput unless img (H, W[, 3]) is width x height px, as ``other`` says."""
    if img.shape[:2] != (height, width):
        raise BadInput(f"{where}: the image is {img.shape[1]}x{img.shape[0]} px but {other} "
                       f"is {width}x{height}")


def camera_model(info, where: str) -> tuple[int, int, np.ndarray]:
    """(width, height, P (3, 4)) of a CameraInfo, checked: a size within the limits, K and P
    finite with focal lengths > 0 and the last rows [0 0 1] / [0 0 1 0] (a calibrated
    pinhole); BadInput naming ``where`` and the field otherwise."""
    w, h = int(info.width), int(info.height)
    if not (1 <= w <= C.MAX_IMAGE_SIDE and 1 <= h <= C.MAX_IMAGE_SIDE):
        raise BadInput(f"{where}: width x height is {w}x{h} px; each must be 1..{C.MAX_IMAGE_SIDE}")
    mats = {}
    for name, shape in (("k", (3, 3)), ("p", (3, 4))):
        m = np.asarray(getattr(info, name), dtype=np.float64).reshape(-1)
        if m.size != shape[0] * shape[1]:
            raise BadInput(f"{where}: {name} has {m.size} values, expected {shape[0] * shape[1]}")
        if not np.isfinite(m).all():
            raise BadInput(f"{where}: {name} has non-finite values ({', '.join(f'{v:g}' for v in m)}); "
                           "expected a calibrated camera")
        if not m.any():
            raise BadInput(f"{where}: {name} is all zero (an uncalibrated camera); expected "
                           "focal lengths fx, fy > 0")
        m = m.reshape(shape)
        if not (m[0, 0] > 0 and m[1, 1] > 0):
            raise BadInput(f"{where}: {name} has fx={m[0, 0]:g}, fy={m[1, 1]:g}; expected focal "
                           "lengths > 0 px")
        last = (0.0, 0.0, 1.0, 0.0)[:shape[1]]
        if not np.allclose(m[2], last, rtol=0, atol=1e-9):
            raise BadInput(f"{where}: {name}'s last row is {m[2].tolist()}, expected {list(last)}")
        mats[name] = m
    return w, h, mats["p"]


def tf_message(world_T: dict[str, np.ndarray], parents: dict[str, str], t_ns: int) -> dict:
    """TFMessage with parent_T_child for every frame in ``parents`` (child -> parent)."""
    out = []
    for child, parent in parents.items():
        pT = world_T[parent] if parent != C.WORLD_FRAME else np.eye(4)
        rel = np.linalg.solve(pT, world_T[child])
        out.append({"header": header(t_ns, parent), "child_frame_id": child,
                    "transform": matrix_to_transform(rel)})
    return {"transforms": out}


def imu_message(t_ns: int, frame: str, q: np.ndarray, gyro: np.ndarray, accel: np.ndarray,
                cov_q: float, cov_w: float, cov_a: float) -> dict:
    def vec(v):
        return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}
    return {"header": header(t_ns, frame),
            "orientation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
            "orientation_covariance": np.diag([cov_q] * 3).reshape(-1),
            "angular_velocity": vec(gyro),
            "angular_velocity_covariance": np.diag([cov_w] * 3).reshape(-1),
            "linear_acceleration": vec(accel),
            "linear_acceleration_covariance": np.diag([cov_a] * 3).reshape(-1)}


def keypoints2d_message(t_ns: int, ann, is_val: bool, run: int, image_name: str,
                        image_topic: str = C.TOPIC_IMAGE) -> dict:
    return {"header": header(t_ns, C.CAMERA_OPTICAL_FRAME), "names": list(C.KEYPOINTS),
            "x": ann.uv[:, 0], "y": ann.uv[:, 1], "visibility": ann.visibility.astype(np.uint8),
            "bbox": ann.bbox, "objpos": ann.objpos, "scale": ann.scale,
            "is_validation": bool(is_val), "run": int(run), "image_name": image_name,
            "image_topic": image_topic, "score": truth_score(ann.uv)}


def keypoints3d_message(t_ns: int, ann, is_val: bool, run: int) -> dict:
    return {"header": header(t_ns, C.CAMERA_OPTICAL_FRAME), "names": list(C.KEYPOINTS),
            "u": ann.uv[:, 0], "v": ann.uv[:, 1], "x": ann.xyz[:, 0], "y": ann.xyz[:, 1],
            "z": ann.xyz[:, 2], "is_validation": bool(is_val), "run": int(run),
            "score": truth_score(ann.uv)}


def truth_score(uv: np.ndarray) -> np.ndarray:
    """Score of an annotation: 1 where the keypoint projects (finite uv), 0 where not."""
    return np.isfinite(np.asarray(uv, dtype=np.float64)).all(axis=-1).astype(np.float64)


def imu_records(frame: str, t_ns: np.ndarray, q: np.ndarray, gyro: np.ndarray, accel: np.ndarray,
                cov_q: float, cov_w: float, cov_a: float) -> Records:
    """CDR bytes of N ``sensor_msgs/Imu`` messages at once (the IMU streams are the bulk of a
    collection log; encoding them one dict at a time cost more than rendering the images).

    Byte-for-byte what ``imu_message`` + the schema codec give (tests/pose/test_messages.py):
    encapsulation, stamp, frame_id (uint32 length with NUL), padding to 8, then 37 float64.
    """
    name = frame.encode() + b"\x00"
    pad = (-(12 + len(name))) % 8
    dt = np.dtype([("enc", "u1", 4), ("sec", "<i4"), ("nsec", "<u4"), ("slen", "<u4"),
                   ("s", "u1", len(name)), ("pad", "u1", pad), ("d", "<f8", 37)])
    n = len(t_ns)
    rec = np.zeros(n, dtype=dt)
    rec["enc"] = np.frombuffer(b"\x00\x01\x00\x00", np.uint8)
    t = np.asarray(t_ns, dtype=np.int64)
    rec["sec"], rec["nsec"] = t // 1_000_000_000, t % 1_000_000_000
    rec["slen"] = len(name)
    rec["s"] = np.frombuffer(name, np.uint8)
    d = rec["d"]
    d[:, 0:4] = q
    d[:, 4:13] = np.diag([cov_q] * 3).reshape(-1)
    d[:, 13:16] = gyro
    d[:, 16:25] = np.diag([cov_w] * 3).reshape(-1)
    d[:, 25:28] = accel
    d[:, 28:37] = np.diag([cov_a] * 3).reshape(-1)
    return Records(rec.tobytes(), dt.itemsize)


class Records:
    """Equal-size encoded messages in one buffer; ``records[i]`` is message i's bytes."""

    def __init__(self, raw: bytes, size: int):
        self.raw, self.size = raw, size

    def __len__(self) -> int:
        return len(self.raw) // self.size

    def __getitem__(self, i: int) -> bytes:
        return self.raw[i * self.size:(i + 1) * self.size]
