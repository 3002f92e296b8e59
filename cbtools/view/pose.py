"""Rerun drawings of the pose-dataset types: skeletons over the camera image, 3D keypoints,
occlusion rectangles. Images, camera info, TF and IMU plots come from Rerun's MCAP loader
(entity path = topic), so the overlays are logged under the image's own entity."""

from __future__ import annotations

import numpy as np

from cbtools.pose.constants import (
    KEYPOINTS,
    SKELETON,
    TOPIC_IMAGE,
    TOPIC_KEYPOINTS_3D,
    TOPIC_POSE_2D,
    TOPIC_POSE_3D,
    TOPIC_POSE_FUSED,
    TOPIC_POSE_IMU,
    VIS_OCCLUDED,
    VIS_OUTSIDE,
    VIS_VISIBLE,
)
from cbtools.view.registry import blueprint, has, panels, renderer, state

COLOURS = {VIS_VISIBLE: (40, 220, 60), VIS_OCCLUDED: (255, 60, 40), VIS_OUTSIDE: (150, 150, 150)}
"""Visible green, occluded red (outside-the-image keypoints are not drawn)."""


def image_plane(frame_id: str) -> str:
    """The frame Rerun's MCAP loader gives a camera's images: `<optical frame>_image_plane`
    (the Pinhole it makes of CameraInfo joins it to the optical frame)."""
    return f"{frame_id or 'camera_optical'}_image_plane"


def _vis(msg) -> np.ndarray:
    v = msg.visibility
    return np.frombuffer(bytes(v), dtype=np.uint8) if not isinstance(v, np.ndarray) else v.astype(np.uint8)


ESTIMATES = {TOPIC_POSE_2D: ("vision 2D", (255, 150, 0)), TOPIC_POSE_3D: ("vision 3D", (255, 220, 0)),
             TOPIC_POSE_IMU: ("IMU", (70, 150, 255)), TOPIC_POSE_FUSED: ("fused", (230, 60, 230))}
"""Estimate topic -> (name, colour) of its skeleton (Fig 2.19: truth, vision, sensor, fused).
The truth (annotation) is white bones with keypoints coloured by visibility."""
_image_topic: dict[str, str] = state({})


def _estimate_skeleton(rr, base: str, xy: np.ndarray, names, label: str, colour, plane,
                       score=None) -> None:
    """Keypoints and bones of one estimate over the image, in the topic's colour."""
    shown = np.isfinite(xy).all(axis=1)
    labels = [f"{label}: {n}" + (f" ({s:.2f})" if score is not None and len(score) == len(names) else "")
              for n, s in zip(np.array(names)[shown], (np.asarray(score)[shown] if score is not None
                                                       and len(score) == len(names) else shown[shown]))]
    rr.log(base + "/keypoints", rr.Points2D(xy[shown], colors=colour, radii=2.0, labels=labels), plane)
    idx = {k: i for i, k in enumerate(names)}
    bones = [[xy[idx[a]], xy[idx[b]]] for a, b in SKELETON
             if a in idx and b in idx and shown[idx[a]] and shown[idx[b]]]
    rr.log(base + "/skeleton", rr.LineStrips2D(bones, colors=colour, radii=1.0, labels=label), plane)


@renderer("cbtools_msgs/msg/Keypoints2D")
def draw_keypoints2d(rr, entity: str, msg, log_time_ns: int) -> None:
    """Annotation: keypoints coloured by visibility, bones and the bbox, over the image they
    annotate. Estimate (/pose2d/keypoints): its skeleton in its own colour over the image."""
    image = (msg.image_topic or TOPIC_IMAGE).rstrip("/")
    _image_topic["image"] = image
    if entity in ESTIMATES:
        label, colour = ESTIMATES[entity]
        xy = np.column_stack([np.asarray(msg.x), np.asarray(msg.y)]) + 0.5
        _estimate_skeleton(rr, image + "/estimates" + entity, xy, list(msg.names), label, colour,
                           rr.CoordinateFrame(image_plane(msg.header.frame_id)),
                           getattr(msg, "score", None))
        return
    base = image + "/annotation"
    plane = rr.CoordinateFrame(image_plane(msg.header.frame_id))
    vis = _vis(msg)
    # Rerun puts the centre of pixel (0, 0) at (0.5, 0.5); cbtools (ROS) at (0, 0).
    xy = np.column_stack([np.asarray(msg.x), np.asarray(msg.y)]) + 0.5
    shown = (vis != VIS_OUTSIDE) & np.isfinite(xy).all(axis=1)
    rr.log(base + "/keypoints", rr.Points2D(
        xy[shown], colors=[COLOURS[int(v)] for v in vis[shown]], radii=2.5,
        labels=[f"{n} ({'visible' if v == VIS_VISIBLE else 'occluded'})"
                for n, v in zip(np.array(msg.names)[shown], vis[shown])]), plane)
    idx = {k: i for i, k in enumerate(msg.names)}
    bones = [[xy[idx[a]], xy[idx[b]]] for a, b in SKELETON
             if a in idx and b in idx and shown[idx[a]] and shown[idx[b]]]
    rr.log(base + "/skeleton", rr.LineStrips2D(bones, colors=(255, 255, 255), radii=1.0), plane)
    b = np.asarray(msg.bbox, dtype=np.float64)
    if np.isfinite(b).all():
        rr.log(base + "/bbox", rr.Boxes2D(mins=b[:2], sizes=b[2:] - b[:2] + 1.0, colors=(60, 160, 255),
                                          labels=f"scale {msg.scale:.2f}"), plane)


@renderer("cbtools_msgs/msg/Keypoints3D")
def draw_keypoints3d(rr, entity: str, msg, log_time_ns: int) -> None:
    """Keypoints and bones in the camera optical frame (m): the truth green and orange, an
    estimate in its topic's colour, and also projected over the image (u, v)."""
    frame = rr.CoordinateFrame(msg.header.frame_id or "camera_optical")
    p = np.column_stack([np.asarray(msg.x), np.asarray(msg.y), np.asarray(msg.z)])
    label, colour = ESTIMATES.get(entity, ("truth", None))
    shown = np.isfinite(p).all(axis=1)
    names = np.array(list(msg.names))
    rr.log(entity + "/keypoints", rr.Points3D(p[shown], labels=[f"{label}: {n}" for n in names[shown]],
                                              radii=0.05, colors=colour or (40, 220, 60)), frame)
    idx = {k: i for i, k in enumerate(msg.names)}
    rr.log(entity + "/skeleton", rr.LineStrips3D(
        [[p[idx[a]], p[idx[b]]] for a, b in SKELETON
         if a in idx and b in idx and shown[idx[a]] and shown[idx[b]]],
        colors=colour or (255, 140, 0), radii=0.03, labels=label), frame)
    if colour is not None:
        uv = np.column_stack([np.asarray(msg.u), np.asarray(msg.v)]) + 0.5
        image = _image_topic.get("image", TOPIC_IMAGE)
        _estimate_skeleton(rr, image + "/estimates" + entity, uv, list(msg.names), label, colour,
                           rr.CoordinateFrame(image_plane(msg.header.frame_id)),
                           getattr(msg, "score", None))


@renderer("cbtools_msgs/msg/OcclusionEvent")
def draw_occlusion(rr, entity: str, msg, log_time_ns: int) -> None:
    """The covered rectangle and what the protocol hid at this point."""
    hidden = [w for w, f in (("IMU missing", msg.imu_missing), ("bucket covered", msg.image_occluded)) if f]
    rr.log(entity + "/status", rr.TextLog(f"point {msg.point}: " + (", ".join(hidden) or "clear")))
    x0, y0, x1, y1 = (int(v) for v in msg.rect)
    if x0 >= 0:
        rr.log(TOPIC_IMAGE + "/occlusion", rr.Boxes2D(mins=[x0, y0], sizes=[x1 - x0 + 1, y1 - y0 + 1],
                                                      colors=(255, 0, 255)),
               rr.CoordinateFrame(image_plane(msg.header.frame_id or "camera_optical")))
    else:
        rr.log(TOPIC_IMAGE + "/occlusion", rr.Clear(recursive=False))


def _imu_frames() -> dict[str, str]:
    """IMU frame -> body (cabin, boom, stick, bucket) for every rig."""
    from cbtools.sim.excavator import MACHINES, make_rig

    out = {}
    for m in MACHINES:
        out.update({frame: body for body, frame in make_rig(m).imu_frames.items()})
    return out


_IMU_FRAMES: dict[str, str] = {}
PLOTS = "/plots/imu_vs_truth"
IMU_PLOTS = "/plots/imu"
BODIES = ("cabin", "boom", "stick", "bucket")
IMU_RGB, TRUTH_RGB = (80, 160, 255), (255, 255, 255)
GYRO_RGB = [(230, 60, 60), (60, 200, 60), (70, 120, 255)]  # x red, y green, z blue
ACCEL_RGB = [(255, 140, 140), (150, 240, 150), (150, 180, 255)]
_styled: set[str] = state(set())


def _series(rr, path: str, name: str, color, points: bool = False) -> None:
    """A plot line's name and colour, once per entity (static)."""
    if path in _styled:
        return
    _styled.add(path)
    if points:  # truth is sampled at the image triggers only: dots joined
        rr.log(path, rr.SeriesLines(colors=[color], names=[name], widths=[1.0]),
               rr.SeriesPoints(colors=[color], names=[name], marker_sizes=[3.0]), static=True)
    else:
        rr.log(path, rr.SeriesLines(colors=[color], names=[name]), static=True)


def _angles(q) -> tuple[float, float]:
    """world_q_body (x, y, z, w) -> (yaw, pitch) in degrees (ZYX)."""
    from scipy.spatial.transform import Rotation

    yaw, pitch, _ = Rotation.from_quat(q).as_euler("ZYX", degrees=True)
    return float(yaw), float(pitch)


@renderer("sensor_msgs/msg/Imu", topics="/imu/*")
def draw_imu_angles(rr, entity: str, msg, log_time_ns: int) -> None:
    """Yaw and pitch of a rig IMU's orientation output, beside the truth from /tf."""
    if not _IMU_FRAMES:
        _IMU_FRAMES.update(_imu_frames())
    body = _IMU_FRAMES.get(msg.header.frame_id)
    if body is None:
        return
    o = msg.orientation
    yaw, pitch = _angles([o.x, o.y, o.z, o.w])
    for angle, value in (("yaw", yaw), ("pitch", pitch)):
        _series(rr, f"{PLOTS}/{body}/{angle}/imu", "IMU", IMU_RGB)
        rr.log(f"{PLOTS}/{body}/{angle}/imu", rr.Scalars(value))
    w, a = msg.angular_velocity, msg.linear_acceleration
    for kind, v, colors in (("gyro", w, GYRO_RGB), ("accel", a, ACCEL_RGB)):
        path = f"{IMU_PLOTS}/{body}/{kind}"
        if path not in _styled:
            _styled.add(path)
            rr.log(path, rr.SeriesLines(colors=colors, names=[f"{kind} {c}" for c in "xyz"]), static=True)
        rr.log(path, rr.Scalars([float(v.x), float(v.y), float(v.z)]))


@renderer("tf2_msgs/msg/TFMessage")
def draw_truth_angles(rr, entity: str, msg, log_time_ns: int) -> None:
    """Truth yaw and pitch of every IMU-carrying link, at each trigger of a pose log."""
    from scipy.spatial.transform import Rotation

    if not any(ts.child_frame_id == KEYPOINTS[0] for ts in msg.transforms):
        return  # not a pose-dataset TF tree
    if not _IMU_FRAMES:
        _IMU_FRAMES.update(_imu_frames())
    edges = {ts.child_frame_id: ts for ts in msg.transforms}
    for frame, body in _IMU_FRAMES.items():
        if frame not in edges:
            continue
        R, f = Rotation.identity(), frame
        while f in edges:
            r = edges[f].transform.rotation
            R = Rotation.from_quat([r.x, r.y, r.z, r.w]) * R
            f = edges[f].header.frame_id
        yaw, pitch = _angles(R.as_quat())
        for angle, value in (("yaw", yaw), ("pitch", pitch)):
            _series(rr, f"{PLOTS}/{body}/{angle}/truth", "truth (TF)", TRUTH_RGB, points=True)
            rr.log(f"{PLOTS}/{body}/{angle}/truth", rr.Scalars(value))


CLASS_RGB = {"background": (0, 0, 0), "machine": (255, 220, 0), "cabin": (255, 140, 0),
             "boom": (230, 40, 40), "stick": (40, 120, 255), "bucket": (200, 60, 255),
             "ground": (120, 90, 60), "mound": (170, 130, 80), "truck": (0, 190, 190),
             "distractor": (255, 120, 200), "camera_arm": (128, 128, 128)}
"""Segmentation class colours, by part (SegmentationLabels.parts)."""
SEGMENTATION = "/camera/segmentation/classes"
_segmentation_frames: dict[str, str] = {}


@renderer("cbtools_msgs/msg/SegmentationLabels")
def draw_labels(rr, entity: str, msg, log_time_ns: int) -> None:
    """The class of each label id as an annotation context (colours and names in the
    viewer, a legend beside it)."""
    ids = [int(i) for i in list(msg.ids)]  # uint8[] decodes as bytes
    rows = []
    for i, name, part in zip(ids, msg.names, msg.parts):
        rows.append(rr.AnnotationInfo(id=i, label=f"{part}: {name}" if part != name else part,
                                      color=CLASS_RGB.get(part, (255, 255, 255))))
    rr.log(SEGMENTATION, rr.AnnotationContext(rows), static=True)
    legend = "\n".join(f"| {i} | {part} | {name} | #{bytes(CLASS_RGB.get(part, (255, 255, 255))).hex()} |"
                       for i, name, part in sorted(zip(ids, msg.names, msg.parts)))
    rr.log(SEGMENTATION + "/legend", rr.TextDocument(
        "| id | class | link or object | colour |\n|---|---|---|---|\n" + legend,
        media_type="text/markdown"))


@renderer("sensor_msgs/msg/Image", topics="*/segmentation/image_raw")
def draw_segmentation(rr, entity: str, msg, log_time_ns: int) -> None:
    """The mono8 label image as a segmentation image (Rerun's loader shows it as depth)."""
    if msg.encoding not in ("mono8", "8UC1"):
        return
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    buf = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if step < w or len(buf) < h * step:
        return
    ids = buf[: h * step].reshape(h, step)[:, :w]
    rr.log(SEGMENTATION, rr.SegmentationImage(ids, opacity=1.0),
           rr.CoordinateFrame(image_plane(msg.header.frame_id)))


ESTIMATORS = ("train-2d", "infer-2d", "train-3d", "infer-3d", "imu-pose", "train-fusion", "fuse",
              "score-pose")
ERRORS = "/score"
"""Where score-pose's per-frame error series are (plotted when present)."""


def _is_pose(paths: list[str]) -> bool:
    return any(p.startswith(("/pose/", "/pose2d/", "/pose3d/", "/pose_imu/", "/pose_fused/", "/imu/"))
               or p == TOPIC_IMAGE for p in paths)


@blueprint("collect-excavator", "annotate", "occlude", "import-images", *ESTIMATORS, when=_is_pose)
def pose_blueprint(rrb, paths: list[str]):
    """Image with keypoints, skeleton and bbox and every estimate's skeleton over it; depth;
    segmentation in class colours with its legend; the 3D skeletons in the camera frame (truth
    and estimates) and in the TF tree; per body IMU plots; score-pose's error plots."""
    images = []
    image = next((t for t in (TOPIC_IMAGE, TOPIC_IMAGE + "/compressed") if has(paths, t)), None)
    if image is not None:
        images.append(rrb.Spatial2DView(origin=image, name="image + skeletons (truth white, "
                                        "2D orange, 3D yellow, IMU blue, fused magenta)"))
    camera = [t for t in (TOPIC_KEYPOINTS_3D, *ESTIMATES) if has(paths, t) and t != TOPIC_POSE_2D]
    if len(camera) > 1 or any(t in ESTIMATES for t in camera):
        images.append(rrb.Spatial3DView(
            origin="/", contents=[f"+ {c}/**" for c in camera], name="3D skeletons (camera frame)",
            spatial_information=rrb.SpatialInformation(target_frame="camera_optical")))
    if has(paths, SEGMENTATION):
        images.append(rrb.Spatial2DView(origin=SEGMENTATION, contents=["+ $origin", "- $origin/legend"],
                                        name="segmentation (classes)"))
    from cbtools.pose.constants import TOPIC_DEPTH

    if has(paths, TOPIC_DEPTH):
        images.append(rrb.Spatial2DView(origin=TOPIC_DEPTH, name="depth"))
    three = [c for c in ("/tf", TOPIC_KEYPOINTS_3D, "/camera/camera_info") if has(paths, c)]
    top = list(images)
    if three:
        top.append(rrb.Spatial3DView(origin="/", contents=[f"+ {c}/**" for c in three],
                                     name="3D skeleton (world)",
                                     spatial_information=rrb.SpatialInformation(target_frame="world")))
    tabs = []
    imu = [rrb.TimeSeriesView(origin=f"{IMU_PLOTS}/{b}/{k}", name=f"{b} {k}")
           for b in BODIES for k in ("gyro", "accel") if f"{IMU_PLOTS}/{b}/{k}" in paths]
    if imu:
        tabs.append(rrb.Grid(*imu, grid_columns=4, name="IMU gyro (rad/s), accel (m/s2)"))
    truth = [rrb.TimeSeriesView(origin=f"{PLOTS}/{b}/{a}", name=f"{b} {a} (deg)")
             for b in BODIES for a in ("yaw", "pitch") if has(paths, f"{PLOTS}/{b}/{a}")]
    if truth:
        tabs.append(rrb.Grid(*truth, grid_columns=4, name="IMU vs truth"))
    errors = sorted({p.rsplit("/", 1)[0] for p in paths if p.startswith(ERRORS + "/")})
    if errors:
        tabs.append(rrb.Grid(*[rrb.TimeSeriesView(origin=e, name=e[len(ERRORS) + 1:]) for e in errors],
                             name="estimate errors (score-pose)"))
    if SEGMENTATION + "/legend" in paths:
        tabs.append(rrb.TextDocumentView(origin=SEGMENTATION + "/legend", name="segmentation legend"))
    rows = [rrb.Horizontal(*top)] if top else []
    if tabs:
        rows.append(rrb.Tabs(*tabs))
    return rrb.Blueprint(rrb.Vertical(*rows, row_shares=[3, 2][: len(rows)]), *panels(rrb))
