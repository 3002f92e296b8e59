"""The demonstrations' log IO: geometry_msgs/PoseStamped messages <-> (N, 7) tile poses.

`pose_msg` writes one pose (collect-demos, the trial paths of evaluate / lfd-experiment,
run-ctrl); `read_poses` / `pose_topics` read the PoseStamped topics of a log (ik,
lfd-experiment, render-demos); `load_demos` reads every demonstration matching a topic glob,
checked to be in one frame (align, gc, refine). Topic names: `cbtools.lfd.names`.
"""

from __future__ import annotations

import fnmatch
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
               min_count: int = 2, unaligned: bool = False,
               flag: str = "--topic") -> Demos:
    """PoseStamped channels matching ``pattern`` in every file; a file with no match but a
    single PoseStamped channel is one demo named after the file.

    Too few: BadInput listing the PoseStamped topics the inputs do have and the ``--topic``
    glob that selects them (`suggest_glob`; ``flag``: the option that takes it), or, with
    none, the topics and types there are. ``unaligned``: the caller wants aligned
    demonstrations (gc): other PoseStamped topics are taken for unaligned ones and
    `cbtools align` is named first."""
    names, sources, poses, times, frames = [], [], [], [], {}
    present: dict[str, tuple[str, int | None]] = {}   # every topic of the inputs: (type, count)
    for path in paths:
        with LogReader(path) as r:
            for c in r.channels():
                present.setdefault(c.topic, (c.schema, c.count))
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
                       f"(PoseStamped topics matching '{pattern}'), found {len(poses)}: {found}"
                       + _topic_hint(paths, present, pattern, unaligned, flag))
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


MAX_LISTED = 6
"""Topics an error message names before it says 'and N more'."""


def _listed(items: list[str]) -> str:
    more = len(items) - MAX_LISTED
    return ", ".join(items[:MAX_LISTED]) + (f" and {more} more" if more > 0 else "")


def _varying(parts: list[str]) -> str:
    """One glob for strings (no '/'): the common prefix and suffix around '*'."""
    if len(set(parts)) == 1:
        return parts[0]
    pre = _common_prefix(parts)
    suf = _common_prefix([p[len(pre):][::-1] for p in parts])[::-1]
    return f"{pre}*{suf}"


def _common_prefix(items: list[str]) -> str:
    lo, hi = min(items), max(items)
    k = 0
    while k < min(len(lo), len(hi)) and lo[k] == hi[k]:
        k += 1
    return lo[:k]


def suggest_glob(topics: list[str], avoid: list[str] = ()) -> str | None:
    """A glob (anchored, `fnmatch.fnmatchcase` as `LogReader.topics`) matching every one of
    ``topics`` and none of ``avoid``: name segment by segment with '*' for the varying part
    ('/demo1/pose', '/demo2/pose' -> '/demo*/pose'), else one common prefix and suffix;
    None when neither does."""
    topics = sorted(set(topics))
    if not topics:
        return None
    candidates = []
    split = [t.split("/") for t in topics]
    if len({len(p) for p in split}) == 1:
        candidates.append("/".join(_varying(list(seg)) for seg in zip(*split)))
    candidates.append(_varying(topics))
    for glob in candidates:
        glob = glob.replace("**", "*")
        if (all(fnmatch.fnmatchcase(t, glob) for t in topics)
                and not any(fnmatch.fnmatchcase(t, glob) for t in avoid)):
            return glob
    return None


def _topic_hint(paths: list[Path], present: dict[str, tuple[str, int | None]], pattern: str,
                unaligned: bool, flag: str) -> str:
    """The end of `load_demos`' too-few sentence: what the inputs hold instead."""
    pose = [t for t, (ty, _) in sorted(present.items()) if ty == N.POSE_TYPE
            and not fnmatch.fnmatchcase(t, pattern)]
    if not present:
        return "; the input has no topics at all"
    if not pose:
        if any(ty == N.POSE_TYPE for ty, _ in present.values()):
            return ""
        there = _listed([f"{t} ({ty})" for t, (ty, _) in sorted(present.items())])
        return f"; the input has no {N.POSE_TYPE} topic at all, only {there}"
    glob = suggest_glob(pose, [t for t, (ty, _) in present.items() if ty != N.POSE_TYPE])
    select = (f"{flag} '{glob}'" if glob else f"a {flag} glob (no single one selects them all "
              "and nothing else)")
    counts = {present[t][1] for t in pose}
    if unaligned:
        same = len(counts) == 1 and None not in counts
        default = all(fnmatch.fnmatchcase(t, N.DEMO_GLOB) for t in pose)
        topic = f" --topic '{glob}'" if glob and not default else ""
        return (f"; the PoseStamped topics there ({_listed(pose)}) look like unaligned "
                f"demonstrations: run `cbtools align {' '.join(map(str, paths))}{topic} -o aligned.mcap` "
                f"first and gc on aligned.mcap"
                + (f" (or, if they are aligned already, select them with {select})" if same else ""))
    return f"; the PoseStamped topics there are {_listed(pose)}: select them with {select}"
