"""Names shared by the pose stages, views and tests: keypoints, topics, frames, codes.

Keypoints (Appendix A order: cabin, boom, stick, bucket — ``Y2d = (Xc, Yc, Xbo, Ybo, Xs, Ys,
Xbu, Ybu)``):

* ``cabin``        the boom foot pin, where the boom meets the cabin (KUKA rig: the A2 axis),
* ``boom_stick``   the pin between boom and stick (KUKA rig: the A3 axis),
* ``stick_bucket`` the pin between stick and bucket (KUKA rig: the A5 wrist axis),
* ``bucket_tip``   the middle of the bucket's cutting edge.

Each keypoint is also a TF frame of the same name whose origin is the keypoint.
"""

from __future__ import annotations

from cbtools.sim.excavator import (  # noqa: F401
    IMU_BODIES,
    KEYPOINTS,
    LABEL_BACKGROUND,
    LABEL_CAMERA_ARM,
    LABEL_DISTRACTOR,
    LABEL_GROUND,
    LABEL_MOUND,
    LABEL_TRUCK,
    MACHINES,
)
from cbtools.sim.excavator import WORLD as WORLD_FRAME  # noqa: F401 - re-exported: C.WORLD_FRAME (pose modules, tests)

SKELETON: tuple[tuple[str, str], ...] = (
    ("cabin", "boom_stick"),        # boom
    ("boom_stick", "stick_bucket"),  # stick
    ("stick_bucket", "bucket_tip"),  # bucket
)
"""Keypoint pairs drawn as bones."""

# Visibility codes (MPII-like, Appendix A ``joint_self`` V).
VIS_OUTSIDE = 0
"""Keypoint projects outside the image (or behind the camera)."""
VIS_OCCLUDED = 1
"""Keypoint inside the image but hidden by something else."""
VIS_VISIBLE = 2
"""Keypoint seen in the image."""

SCALE_REFERENCE_PX = 200.0
"""``scale`` is the machine's bounding-box height divided by this (MPII convention)."""

# Frames.
CAMERA_FRAME = "camera_link"
"""Camera body frame (REP 103: x forward, y left, z up)."""
CAMERA_OPTICAL_FRAME = "camera_optical"
"""Camera optical frame (REP 103 optical: z forward, x right, y down); CameraInfo frame_id."""

# Topics.
TOPIC_IMAGE = "/camera/image_raw"
"""sensor_msgs/msg/Image rgb8 (``--image-format raw``)."""
TOPIC_IMAGE_COMPRESSED = "/camera/image_raw/compressed"
"""sensor_msgs/msg/CompressedImage png|jpeg (``--image-format png|jpeg``)."""
TOPIC_CAMERA_INFO = "/camera/camera_info"
TOPIC_DEPTH = "/camera/depth/image_raw"
"""sensor_msgs/msg/Image 16UC1, depth along the optical z axis in mm, 0 = nothing there."""
TOPIC_SEGMENTATION = "/camera/segmentation/image_raw"
"""sensor_msgs/msg/Image mono8, one label id per pixel (see TOPIC_LABELS)."""
TOPIC_LABELS = "/camera/segmentation/labels"
"""cbtools_msgs/msg/SegmentationLabels, written once before the first image."""
TOPIC_TF = "/tf"
TOPIC_JOINTS = "/machine/joint_states"
"""sensor_msgs/msg/JointState, ground truth from the simulated encoders."""
TOPIC_CAPTURE = "/capture"
"""cbtools_msgs/msg/Capture, one per trigger: run (camera pose), trigger index, task, camPose."""
TOPIC_IMU_PREFIX = "/imu/"
TOPIC_KEYPOINTS_2D = "/pose/keypoints2d"
TOPIC_KEYPOINTS_3D = "/pose/keypoints3d"
TOPIC_OCCLUSION = "/occlusion"
"""cbtools_msgs/msg/OcclusionEvent, one per protocol point."""
TOPIC_POSE_2D = "/pose2d/keypoints"
"""cbtools_msgs/msg/Keypoints2D, one per image: the 2D network's estimate (infer-2d)."""
TOPIC_POSE_3D = "/pose3d/keypoints"
"""cbtools_msgs/msg/Keypoints3D, one per image: the lifting network's estimate (infer-3d)."""
TOPIC_POSE_IMU = "/pose_imu/keypoints"
"""cbtools_msgs/msg/Keypoints3D, one per image: forward kinematics of the IMUs (imu-pose)."""
TOPIC_POSE_FUSED = "/pose_fused/keypoints"
"""cbtools_msgs/msg/Keypoints3D, one per image: EKF or DNN fusion (fuse)."""
ESTIMATE_TOPICS = (TOPIC_POSE_2D, TOPIC_POSE_3D, TOPIC_POSE_IMU, TOPIC_POSE_FUSED)
"""Every topic a pose estimator writes."""

MEDIA_JSON = "application/json"
ATTACH_MPII = "annotations_mpii.json"
ATTACH_H36M = "annotations_h36m.json"
TOPIC_IMPORT_SKIPPED = "/import/skipped"
"""std_msgs/msg/String, one per image import-images skipped: 'NAME: reason'."""


def imu_topic(link: str) -> str:
    """Topic of the IMU on body ``link`` (one of IMU_BODIES: cabin, boom, stick, bucket)."""
    return f"{TOPIC_IMU_PREFIX}{link}"


# Limits: work a pose stage refuses before it starts, and sizes it refuses to decode. Each
# refusal is one sentence giving the estimate (or the size found) and the limit's name here.
GiB = 1 << 30

MAX_OUTPUT_BYTES = 64 * GiB
"""Most bytes a pose stage plans to write: collect-excavator's uncompressed estimate (images,
depth, labels, TF, encoder and IMU messages), import-images' total image file size."""
MAX_STREAM_SAMPLES = 20_000_000
"""Most encoder + IMU samples collect-excavator simulates; they are held in memory at once
(about 550 bytes each, so about 11 GB)."""
MAX_IMAGE_SIDE = 16384
"""Largest width or height, px, of an image or CameraInfo a pose stage accepts."""
MAX_IMAGE_PIXELS = 89_478_485
"""Largest width * height of an image a pose stage decodes (PIL's own decompression-bomb
threshold, ``PIL.Image.MAX_IMAGE_PIXELS``); checked from the header, before decoding."""
MAX_IMAGE_FILE_BYTES = 256 << 20
"""Largest image file import-images reads (256 MiB)."""
MAX_IMPORT_IMAGES = 1_000_000
"""Most image files import-images takes from one folder."""
MAX_TEXT_FILE_BYTES = 256 << 20
"""Largest annotation JSON or IMU CSV import-images reads (256 MiB)."""
MAX_WORKERS = 64
"""Most rendering processes collect-excavator starts."""
MAX_TRIGGERS = 10_000
"""Most trigger points per run (one ~20 s work cycle)."""
MAX_RATE_HZ = 10_000.0
"""Highest encoder or IMU rate, Hz."""
MAX_DURATION_S = 1.0e6
"""Longest IMU time constant or mean episode length (disturbance, dropout, recovery), s."""
MAX_NOISE = 1.0e3
"""Largest IMU noise density, bias or drift figure accepted (SI units): far beyond any real
IMU, and its square times the rate is still a finite covariance."""
MAX_PROTOCOL_POINTS = 1000
"""Most occlusion-protocol points per repeat (the paper uses 16)."""
MAX_CAMERA_DISTANCE_M = 1000.0
"""Farthest a --camera-pose may be from the world origin, m (the far clip is 60 m)."""
