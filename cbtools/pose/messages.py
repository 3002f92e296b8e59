"""Message dicts of the pose logs (ROS 2 standard types and cbtools_msgs), and image decoding."""

from __future__ import annotations

import io

import numpy as np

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


def decode_image(msg) -> np.ndarray:
    """sensor_msgs Image (rgb8, bgr8, mono8, 16UC1) or CompressedImage -> numpy array."""
    if hasattr(msg, "format") and not hasattr(msg, "encoding"):
        from PIL import Image

        return np.asarray(Image.open(io.BytesIO(bytes(msg.data))).convert("RGB"))
    data = np.frombuffer(bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data.tobytes(),
                         dtype=np.uint8)
    h, w, enc = int(msg.height), int(msg.width), msg.encoding
    if enc in ("rgb8", "bgr8"):
        img = data.reshape(h, int(msg.step))[:, :3 * w].reshape(h, w, 3)
        return img[:, :, ::-1] if enc == "bgr8" else img
    if enc in ("mono8", "8UC1"):
        return data.reshape(h, int(msg.step))[:, :w]
    if enc in ("16UC1", "mono16"):
        return data.reshape(h, int(msg.step)).view("<u2")[:, :w]
    raise ValueError(f"image encoding '{enc}' is not supported (rgb8, bgr8, mono8, 16UC1)")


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
            "image_topic": image_topic}


def keypoints3d_message(t_ns: int, ann, is_val: bool, run: int) -> dict:
    return {"header": header(t_ns, C.CAMERA_OPTICAL_FRAME), "names": list(C.KEYPOINTS),
            "u": ann.uv[:, 0], "v": ann.uv[:, 1], "x": ann.xyz[:, 0], "y": ann.xyz[:, 1],
            "z": ann.xyz[:, 2], "is_validation": bool(is_val), "run": int(run)}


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
