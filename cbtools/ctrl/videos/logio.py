"""Demonstration videos and target scenes of the CTRL method (§3.4.3, Fig 3.22) on logs.

Video <demo> is one ``sensor_msgs/msg/Image`` (rgb8, frame_id ``<view>_camera_optical``) per
frame on ``/video/<demo>/<view>/image_raw`` at the frame's time (log time = header stamp) and
one ``cbtools_msgs/msg/CtrlScene`` on ``/video/<demo>/info`` at the first frame's time; the
videos of one log lie on disjoint time ranges. A target scene <k> is one frame per view on
``/scene/<k>/<view>/image_raw`` and its CtrlScene on ``/scene/<k>/info``. `given_demos` reads
the demonstrations a video is made of (PoseStamped, cbtools.lfd.demos.logio).

Poses (N, 7) [x, y, z, qx, qy, qz, qw] are tile poses, m, world frame; times int ns.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from cbtools.ctrl import names as N
from cbtools.ctrl.videos.scene import Scene, msg_views
from cbtools.errors import BadInput
from cbtools.log import stamp

VIDEO_GAP_NS = 1_000_000_000
"""Time between the end of one video and the start of the next on a log, ns."""


# -- messages -------------------------------------------------------------------------------
def image_msg(rgb: np.ndarray, t_ns: int, view: str) -> dict:
    """sensor_msgs/msg/Image rgb8 of one frame (H, W, 3) uint8."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    return {"header": {"stamp": stamp(int(t_ns)), "frame_id": f"{view}_camera_optical"},
            "height": int(rgb.shape[0]), "width": int(rgb.shape[1]), "encoding": "rgb8",
            "is_bigendian": 0, "step": 3 * int(rgb.shape[1]), "data": rgb.reshape(-1)}


def write_video(writer, name: str, scene: Scene, t: np.ndarray, frames_by_view: dict, views,
                size: int, source: str) -> None:
    """Video `name`: its CtrlScene on /video/<name>/info at t[0] and frames_by_view[view]
    (T, size, size, 3) on /video/<name>/<view>/image_raw at the times t (T,) ns."""
    t = np.asarray(t, np.int64)
    writer.write(N.VIDEO_INFO_TOPIC.format(demo=name), N.SCENE_TYPE,
                 scene.to_msg(int(t[0]), views, size, source), log_time_ns=int(t[0]))
    for view in views:
        frames = frames_by_view[view]
        if len(frames) != len(t):
            raise ValueError(f"{len(frames)} frames of view {view} for {len(t)} times")
        topic = N.VIDEO_TOPIC.format(demo=name, view=view)
        for tn, img in zip(t, frames):
            writer.write(topic, N.IMAGE_TYPE, image_msg(img, int(tn), view), log_time_ns=int(tn))


def write_scene(writer, k: int, scene: Scene, images_by_view: dict, views, size: int,
                source: str = "make-scenes") -> None:
    """Target scene `scene.name`: its CtrlScene on /scene/<name>/info and one frame per view
    (size, size, 3) on /scene/<name>/<view>/image_raw, all at log time k s."""
    t = int(k) * 1_000_000_000
    writer.write(N.SCENE_INFO_TOPIC.format(scene=scene.name), N.SCENE_TYPE,
                 scene.to_msg(t, views, size, source), log_time_ns=t)
    for view in views:
        writer.write(N.SCENE_IMAGE_TOPIC.format(scene=scene.name, view=view), N.IMAGE_TYPE,
                     image_msg(images_by_view[view], t, view), log_time_ns=t)


# -- reading --------------------------------------------------------------------------------
@dataclass
class Video:
    """One demonstration video read back: its scene, frame times (T,) ns and frames per view
    (T, H, W, 3) uint8."""

    name: str
    scene: Scene
    t_ns: np.ndarray
    frames: dict


def _topic_re(template: str) -> re.Pattern:
    pat = re.escape(template).replace(re.escape("{demo}"), "(?P<demo>[^/]+)") \
        .replace(re.escape("{scene}"), "(?P<demo>[^/]+)").replace(re.escape("{view}"), "(?P<view>[^/]+)")
    return re.compile(f"^{pat}$")


def _read_group(path, info_template: str, image_template: str, what: str, tool: str, views=None):
    """{name: (Scene, recorded views, size, info time)} and {name: {view: (times, frames)}}."""
    from cbtools.log import LogReader
    from cbtools.pose.messages import decode_image

    info_re, image_re = _topic_re(info_template), _topic_re(image_template)
    infos, images = {}, {}
    with LogReader(path) as r:
        topics = r.topics()
        info_topics = [t for t in topics if info_re.match(t)]
        image_topics = [t for t in topics if image_re.match(t)]
        example = info_template.format(demo="<demo>", scene="<k>")
        if not info_topics:
            raise BadInput(f"{path}: no {example} topics ({N.SCENE_TYPE}); expected a {tool} log")
        for t in info_topics:
            r.require(t, N.SCENE_TYPE)
        for t in image_topics:
            r.require(t, N.IMAGE_TYPE)
        names_with_info = {info_re.match(t)["demo"] for t in info_topics}
        orphans = sorted(t for t in image_topics if image_re.match(t)["demo"] not in names_with_info)
        if orphans:
            demo = image_re.match(orphans[0])["demo"]
            raise BadInput(f"{path}: topic '{orphans[0]}': {what} without scene messages (no "
                           f"{info_template.format(demo=demo, scene=demo)})")
        for m in r.messages(info_topics):
            name = info_re.match(m.topic)["demo"]
            if name in infos:
                raise BadInput(f"{path}: topic '{m.topic}': more than one {N.SCENE_TYPE} message")
            try:
                scene = Scene.from_msg(m.msg)
                rec_views, size = msg_views(m.msg)
            except (ValueError, TypeError) as exc:
                raise BadInput(f"{path}: topic '{m.topic}': not a valid scene ({exc})") from None
            infos[name] = (scene, rec_views, size, m.log_time_ns)
        logged_views = sorted({image_re.match(t)["view"] for t in image_topics})
        if views is not None:
            for v in views:
                if v not in logged_views:
                    raise BadInput(f"{path}: view '{v}' is not in the log; it has "
                                   f"{', '.join(logged_views) or 'no image topics'}")
        wanted = [t for t in image_topics if views is None or image_re.match(t)["view"] in views]
        shape = None
        for m in r.messages(wanted):
            g = image_re.match(m.topic)
            img = decode_image(m.msg, f"{path}: topic '{m.topic}' at {m.log_time_ns} ns", ("rgb8",))
            if shape is None:
                shape = img.shape
            elif img.shape != shape:
                raise BadInput(f"{path}: topic '{m.topic}': a {img.shape[1]}x{img.shape[0]} px frame "
                               f"among {shape[1]}x{shape[0]} px frames; expected frames of one size")
            ts, fs = images.setdefault(g["demo"], {}).setdefault(g["view"], ([], []))
            ts.append(m.log_time_ns)
            fs.append(img)
    for name, (_scene, _rec_views, size, _) in infos.items():
        if shape is not None and shape[:2] != (size, size):
            raise BadInput(f"{path}: topic '{info_template.format(demo=name, scene=name)}': size {size} px "
                           f"but the frames are {shape[1]}x{shape[0]} px")
    return infos, images


def read_videos(path, views=None) -> list[Video]:
    """The demonstration videos of a render-demos log, in time order; `views` (names) limits
    the frames read (None: every view of the log). BadInput for a log with no
    /video/<demo>/info, a video topic without its info message, frames of different sizes, a
    view that is not in the log, or a video missing a view or with views of different lengths."""
    infos, images = _read_group(path, N.VIDEO_INFO_TOPIC, N.VIDEO_TOPIC, "videos", "render-demos", views)
    want = list(views) if views is not None else sorted({v for d in images.values() for v in d})
    out = []
    for name, (scene, _, _, _t_info) in sorted(infos.items(), key=lambda kv: (kv[1][3], kv[0])):
        per = images.get(name, {})
        missing = [v for v in want if v not in per]
        if missing:
            raise BadInput(f"{path}: {N.VIDEO_TOPIC.format(demo=name, view=missing[0])} is missing; "
                           f"expected a video per view ({', '.join(want)})")
        lens = {v: len(per[v][0]) for v in want}
        if len(set(lens.values())) > 1:
            raise BadInput(f"{path}: video '{name}' has views of different lengths ({lens}); expected "
                           f"the same frames in every view")
        t = np.asarray(per[want[0]][0], np.int64) if want else np.zeros(0, np.int64)
        out.append(Video(name, scene, t, {v: np.stack(per[v][1]) for v in want}))
    return out


def read_scenes(path, views=None) -> list[tuple[Scene, dict]]:
    """The target scenes of a make-scenes log, in log-time order: (Scene, {view: (H, W, 3) uint8}).
    BadInput for a log with no /scene/<k>/info, a scene image topic without its info message,
    frames of different sizes, a view not in the log, a scene missing a view or with more than
    one frame of a view."""
    infos, images = _read_group(path, N.SCENE_INFO_TOPIC, N.SCENE_IMAGE_TOPIC, "scene images",
                                "make-scenes", views)
    want = list(views) if views is not None else sorted({v for d in images.values() for v in d})
    out = []
    for name, (scene, _, _, _t_info) in sorted(infos.items(), key=lambda kv: (kv[1][3], kv[0])):
        per = images.get(name, {})
        got = {}
        for v in want:
            if v not in per:
                raise BadInput(f"{path}: {N.SCENE_IMAGE_TOPIC.format(scene=name, view=v)} is missing; "
                               f"expected the first frame of every view ({', '.join(want)})")
            if len(per[v][1]) != 1:
                raise BadInput(f"{path}: {N.SCENE_IMAGE_TOPIC.format(scene=name, view=v)} has "
                               f"{len(per[v][1])} frames; expected one")
            got[v] = per[v][1][0]
        out.append((scene, got))
    return out


def given_demos(path, pattern: str, cell: str) -> list[tuple[Scene, str, np.ndarray, np.ndarray]]:
    """The demonstrations of a log: (Scene, source "<file>: <topic>", t_ns (N,), poses (N, 7)) per
    PoseStamped topic matching `pattern`. The scene: start = the first position, target = the
    grid cell the last pose rests in (nearest cell centre; BadInput unless the tile ends within
    5 cm of it, level on the grid). Demo names: the topic's middle segment (/demos/<name>/...)
    or the topic without slashes."""
    from cbtools.lfd.demos.logio import pose_topics, read_poses
    from cbtools.sim import ceiling as C

    topics = pose_topics(path, pattern)
    if not topics:
        raise BadInput(f"{path}: no {N.POSE_TYPE} topics match '{pattern}'; expected demonstrations "
                       f"(collect-demos writes /demos/<name>/ee_pose)")
    out, seen = [], set()
    for topic in topics:
        t, poses, _ = read_poses(path, topic)
        if len(t) < 2:
            raise BadInput(f"{path}: topic '{topic}': {len(t)} pose(s); expected a demonstration of at least 2")
        if not np.all(np.isfinite(poses)) or np.any(np.linalg.norm(poses[:, 3:7], axis=1) < 1e-6):
            raise BadInput(f"{path}: topic '{topic}': poses that are not finite or have a zero quaternion")
        if np.any(np.diff(t) < 0):
            raise BadInput(f"{path}: topic '{topic}': log times decrease; expected time order")
        last = poses[-1]
        ix, iy = (round(float(v) / C.MODULE) for v in last[:2])
        centre = C.cell_center(ix, iy)
        if np.hypot(*(last[:2] - centre[:2])) > 0.05 or abs(last[2] - C.GRID_Z) > 0.05:
            raise BadInput(f"{path}: topic '{topic}': the last pose ({last[0]:.3f}, {last[1]:.3f}, "
                           f"{last[2]:.3f}) m is not a tile resting in a grid cell; expected a "
                           f"demonstration ending with the tile set down")
        parts = [p for p in topic.split("/") if p]
        name = parts[1] if len(parts) == 3 else "_".join(parts)
        name = re.sub(r"[^A-Za-z0-9_.-]", "_", name)
        while name in seen:
            name += "_"
        seen.add(name)
        try:
            scene = Scene(name, 0, poses[0, :3], (ix, iy), cell)
            scene.spec()
        except ValueError as exc:
            raise BadInput(f"{path}: topic '{topic}': {exc}") from None
        out.append((scene, f"{path.name if hasattr(path, 'name') else path}: {topic}", t, poses))
    return out
