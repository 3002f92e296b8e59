"""The demonstrations' log IO: geometry_msgs/PoseStamped messages <-> (N, 7) tile poses.

`pose_msg` writes one pose (collect-demos, the trial paths of evaluate / lfd-experiment,
run-ctrl); `read_poses` / `pose_topics` read the PoseStamped topics of a log (ik,
lfd-experiment, render-demos); `load_demos` reads every demonstration matching a topic glob,
checked to be in one frame (align, gc, refine). Topic names: `cbtools.lfd.names`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.lfd import names as N
from cbtools.log import LogReader, read_frame, stamp

POSE_COLS = ["pose_position_x", "pose_position_y", "pose_position_z", "pose_orientation_x",
             "pose_orientation_y", "pose_orientation_z", "pose_orientation_w"]


@dataclass
class Demos:
    names: list[str]
    sources: list[str]
    """'file: topic' per demo, for error messages."""
    poses: list[np.ndarray]
    times: list[np.ndarray]
    frame_id: str


def load_demos(paths: list[Path], pattern: str, what: str = "demonstration",
               min_count: int = 2) -> Demos:
    """PoseStamped channels matching ``pattern`` in every file; a file with no match but a
    single PoseStamped channel is one demo named after the file."""
    names, sources, poses, times, frames = [], [], [], [], {}
    for path in paths:
        with LogReader(path) as r:
            chans = [c for c in r.channels() if c.schema == N.POSE_TYPE]
            matching = set(r.topics(pattern))
            wrong = [c for c in r.channels() if c.topic in matching and c.schema != N.POSE_TYPE]
            if wrong:
                raise BadInput(f"{path}: topic '{wrong[0].topic}' carries {wrong[0].schema}, "
                               f"expected {N.POSE_TYPE} (a {what})")
            hits = [c.topic for c in chans if c.topic in matching]
            if not hits and len(chans) == 1:
                hits, single = [chans[0].topic], True
            else:
                single = False
        for topic in hits:
            df = read_frame(path, topic)
            parts = topic.strip("/").split("/")
            name = Path(path).stem if single else (parts[1] if len(parts) == 3 else "_".join(parts))
            if name in names:
                name = f"{Path(path).stem}_{name}"
            src = f"{path}: topic '{topic}'"
            fids = df["header_frame_id"].unique().to_list()
            if len(fids) > 1:
                raise BadInput(f"{src}: header.frame_id changes within the {what} ({', '.join(fids)})")
            frames[src] = fids[0] if fids else ""
            names.append(name)
            sources.append(src)
            poses.append(df.select(POSE_COLS).to_numpy().astype(float))
            times.append(df["log_time"].to_numpy().astype(np.int64))
    if len(poses) < min_count:
        found = ", ".join(sources) or "none"
        raise BadInput(f"{', '.join(map(str, paths))}: need at least {min_count} {what}(s) "
                       f"(PoseStamped topics matching '{pattern}'), found {len(poses)}: {found}")
    first_src, first = next(iter(frames.items()))
    for src, fid in frames.items():
        if fid != first:
            raise BadInput(f"{what}s are in different frames: {first_src} has header.frame_id "
                           f"'{first}', {src} has '{fid}'; expected one frame")
    return Demos(names, sources, poses, times, first)


def pose_msg(t_ns: int, p: np.ndarray) -> dict:
    return {"header": {"stamp": stamp(int(t_ns)), "frame_id": N.WORLD_FRAME},
            "pose": {"position": dict(zip("xyz", map(float, p[:3]))),
                     "orientation": dict(zip("xyzw", map(float, p[3:7])))}}


def read_poses(path, topic: str) -> tuple[np.ndarray, np.ndarray, str]:
    """(t_ns (N,), poses (N, 7), frame_id) of a PoseStamped topic."""
    df = read_frame(path, topic)
    frames = df["header_frame_id"].unique().to_list()
    return df["log_time"].to_numpy().astype(np.int64), df.select(POSE_COLS).to_numpy().astype(float), ",".join(frames)


def pose_topics(path, pattern: str) -> list[str]:
    with LogReader(path) as r:
        return [t for t in r.topics(pattern) if r.require(t).schema == N.POSE_TYPE]
