"""GC <-> ``cbtools_msgs/msg/GeneralizedCylinder`` (plain dicts for cbtools.log) and the
topic names of the align / gc / reproduce / refine stages.

API
---
gc_to_msg(gc, frame_id, stamp_ns, sample_period_ns, names) -> dict
gc_from_msg(msg, source) -> (GC, info) BadInput naming source and the field;
    info: frame_id, stamp_ns, sample_period_ns, demo_names
pose_msg(row, frame_id, t_ns) -> dict geometry_msgs/PoseStamped from an (x, y, z, qx, qy, qz, qw) row
read_gc(path, topic=GC_TOPIC) -> (GC, info) the first GeneralizedCylinder of a log's topic
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from cbtools.errors import BadInput
from cbtools.lfd.checks import MIN_QUAT_NORM
from cbtools.lfd.gc.gc import GC, GCParams
from cbtools.log import LogReader, stamp, to_ns

GC_TYPE = "cbtools_msgs/msg/GeneralizedCylinder"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
STRING_TYPE = "std_msgs/msg/String"
DEMO_TOPICS = "/demos/*/ee_pose"
ALIGNED_TOPICS = "/aligned/*/ee_pose"
GC_TOPIC = "/gc/cylinder"
TRAJECTORY_TOPIC = "/trajectory/ee_pose"
TRAJECTORY_GC_TOPIC = "/trajectory/gc"
TRAJECTORY_INFO_TOPIC = "/trajectory/info"
REFINE_GC_TOPIC = "/refine/gc"
REFINE_INFO_TOPIC = "/refine/result"


def aligned_topic(name: str) -> str:
    return f"/aligned/{name}/ee_pose"


def pose_msg(row: np.ndarray, frame_id: str, t_ns: int) -> dict:
    x, y, z, qx, qy, qz, qw = (float(v) for v in row)
    return {"header": {"stamp": stamp(t_ns), "frame_id": frame_id},
            "pose": {"position": {"x": x, "y": y, "z": z},
                     "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}


def _points(a: np.ndarray) -> list[dict]:
    return [{"x": x, "y": y, "z": z} for x, y, z in np.asarray(a, float).reshape(-1, 3).tolist()]


def _quats(a: np.ndarray) -> list[dict]:
    return [{"x": x, "y": y, "z": z, "w": w} for x, y, z, w in np.asarray(a, float).reshape(-1, 4).tolist()]


def _arr(items, keys) -> np.ndarray:
    return np.array([[getattr(it, k) for k in keys] for it in items], float).reshape(-1, len(keys))


def gc_to_msg(gc: GC, frame_id: str, stamp_ns: int, sample_period_ns: int,
              names: list[str]) -> dict:
    p = dataclasses.asdict(gc.params)
    return {
        "header": {"stamp": stamp(stamp_ns), "frame_id": frame_id},
        "sample_period_ns": int(sample_period_ns),
        "directrix": _points(gc.directrix),
        "frames": _quats(Rotation.from_matrix(gc.frames).as_quat()),
        "angles": np.asarray(gc.angles, float),
        "radii": np.asarray(gc.radii, float).ravel(),
        "boundaries": _points(gc.boundary()),
        "areas": np.asarray(gc.areas, float),
        "insertion_index": int(gc.insertion_index),
        "critical_indices": np.asarray(gc.critical_indices, np.uint32),
        "critical_orientations": _quats(gc.critical_orientations),
        "mean_orientations": _quats(gc.mean_orientations),
        "plane_point": _points(gc.plane_point)[0],
        "plane_normal": _points(gc.plane_normal)[0],
        "demo_names": list(names),
        "demos": np.asarray(gc.demos, float).ravel(),
        "section_points": np.asarray(gc.section_points, float).ravel(),
        "params_json": json.dumps(p, sort_keys=True),
    }


def _fail(source: str, text: str):
    raise BadInput(f"{source}: {text}" if source else text)


def _params(msg, source: str) -> GCParams:
    text = msg.params_json
    if not text:
        return GCParams()
    try:
        params = json.loads(text)
    except (json.JSONDecodeError, TypeError, RecursionError) as e:
        _fail(source, f"params_json is not valid JSON ({e}); expected the GC parameters as a JSON object")
    if not isinstance(params, dict):
        _fail(source, f"params_json holds a {type(params).__name__}; expected a JSON object of GC parameters")
    known = {f.name for f in dataclasses.fields(GCParams)}
    unknown = sorted(set(params) - known)
    if unknown:
        _fail(source, f"params_json has unknown key(s) {', '.join(unknown)}; "
                      f"expected some of {', '.join(sorted(known))}")
    for k in ("object_size", "plane_axis"):
        if k in params:
            v = params[k]
            if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                               and np.isfinite(x) for x in v)):
                _fail(source, f"params_json {k} is {v!r}; expected three finite numbers")
            params[k] = tuple(float(x) for x in v)
    try:
        return GCParams(**params)
    except (ValueError, TypeError) as e:
        _fail(source, f"params_json: {e}")


def gc_from_msg(msg, source: str = "") -> tuple[GC, dict]:
    """The GC a message holds (exactly what ``reproduce`` needs), and its header info.

    Every field is checked here, the one place that decodes the message: BadInput (one
    sentence naming ``source`` and the field) for arrays whose lengths do not fit n
    cross-sections, A angles and M demos, NaN / infinite values, quaternions that cannot be
    normalised (non-unit ones are normalised), indices outside [0, n) and bad params_json."""
    def finite(name: str, a: np.ndarray) -> np.ndarray:
        bad = ~np.isfinite(a)
        if bad.any():
            k = int(np.flatnonzero(bad.ravel())[0])
            _fail(source, f"{name} has the non-finite value {a.ravel()[k]} at flat index {k}; "
                          "expected finite numbers")
        return a

    def length(name: str, a, expected: int, what: str) -> None:
        if len(a) != expected:
            _fail(source, f"{name} has {len(a)} entries; expected {expected} ({what})")

    def unit(name: str, q: np.ndarray) -> np.ndarray:
        finite(name, q)
        norms = np.linalg.norm(q, axis=-1)
        if len(q) and norms.min() < MIN_QUAT_NORM:
            k = int(np.argmin(norms))
            _fail(source, f"{name}[{k}] has norm {norms[k]:.3g}; expected a quaternion that can be "
                          f"normalised (norm >= {MIN_QUAT_NORM:g})")
        return q / norms[:, None] if len(q) else q

    directrix = finite("directrix", _arr(msg.directrix, "xyz"))
    n = len(directrix)
    if n < 2:
        _fail(source, f"directrix has {n} point(s); expected at least 2 cross-sections")
    angles = finite("angles", np.asarray(msg.angles, float))
    a = len(angles)
    if a < 8:
        _fail(source, f"angles has {a} entries; expected at least 8 boundary samples")
    if not np.allclose(angles, np.arange(a) * (2 * np.pi / a), rtol=0.0, atol=1e-9):
        _fail(source, f"angles are not the {a} uniform samples 2 pi k / {a}; expected the gc stage's angles")
    radii = finite("radii", np.asarray(msg.radii, float))
    length("radii", radii, n * a, f"n * A = {n} cross-sections x {a} angles")
    if radii.min() < 0:
        _fail(source, f"radii has the negative value {radii.min()}; expected radii >= 0")
    frames = unit("frames", _arr(msg.frames, "xyzw"))
    length("frames", frames, n, "one per directrix point")
    boundaries = list(msg.boundaries)
    if boundaries:
        length("boundaries", boundaries, n * a, f"n * A = {n} x {a}, or none")
    areas = finite("areas", np.asarray(msg.areas, float))
    length("areas", areas, n, "one per cross-section")
    ins = int(msg.insertion_index)
    if not 0 <= ins < n:
        _fail(source, f"insertion_index is {ins}; expected a cross-section in [0, {n - 1}]")
    crit = np.asarray(msg.critical_indices, np.int64)
    if len(crit) and (crit.min() < 0 or crit.max() >= n):
        bad = int(crit[(crit < 0) | (crit >= n)][0])
        _fail(source, f"critical_indices holds {bad}; expected cross-sections in [0, {n - 1}]")
    if np.any(np.diff(crit) <= 0):
        _fail(source, "critical_indices are not strictly ascending; expected ascending cross-sections")
    crit_q = unit("critical_orientations", _arr(msg.critical_orientations, "xyzw"))
    length("critical_orientations", crit_q, len(crit), "one per critical index")
    mean_q = unit("mean_orientations", _arr(msg.mean_orientations, "xyzw"))
    length("mean_orientations", mean_q, n, "one per cross-section")
    plane_point = finite("plane_point", _arr([msg.plane_point], "xyz")[0])
    plane_normal = finite("plane_normal", _arr([msg.plane_normal], "xyz")[0])
    norm = float(np.linalg.norm(plane_normal))
    if norm < MIN_QUAT_NORM:
        _fail(source, f"plane_normal has norm {norm:.3g}; expected a unit vector")
    plane_normal = plane_normal / norm
    flat = finite("demos", np.asarray(msg.demos, float))
    if len(flat) % (n * 7):
        _fail(source, f"demos has {len(flat)} values; expected M * n * 7 with n = {n} cross-sections")
    demos = flat.reshape(-1, n, 7)
    m = len(demos)
    if m < 2:
        _fail(source, f"demos holds {m} demonstration(s); expected at least 2")
    q = demos[..., 3:].reshape(-1, 4)
    demos[..., 3:] = unit("demos (orientation)", q).reshape(m, n, 4)
    names = list(msg.demo_names)
    if names:
        length("demo_names", names, m, f"one per demonstration in demos (M = {m})")
    sp = finite("section_points", np.asarray(msg.section_points, float))
    length("section_points", sp, m * n * 3, f"M * n * 3 = {m} x {n} x 3")
    gc = GC(directrix=directrix,
            frames=Rotation.from_quat(frames).as_matrix(),
            angles=angles,
            radii=radii.reshape(n, a),
            section_points=sp.reshape(m, n, 3),
            areas=areas,
            insertion_index=ins,
            critical_indices=crit.astype(int),
            critical_orientations=crit_q.reshape(-1, 4),
            mean_orientations=mean_q,
            plane_point=plane_point,
            plane_normal=plane_normal,
            demos=demos, params=_params(msg, source))
    info = {"frame_id": msg.header.frame_id,
            "stamp_ns": to_ns(msg.header.stamp),
            "sample_period_ns": int(msg.sample_period_ns), "demo_names": names}
    return gc, info


def read_gc(path: Path, topic: str = GC_TOPIC):
    """(GC, info) of the first GeneralizedCylinder on ``topic`` (or the log's only GC topic);
    BadInput naming the file, topic and field for anything the message gets wrong."""
    with LogReader(path) as r:
        if topic not in r.topics():
            alt = [c.topic for c in r.channels() if c.schema == GC_TYPE]
            if not alt:
                r.require(topic, GC_TYPE)
            topic = alt[0]
        r.require(topic, GC_TYPE)
        first = next(iter(r.messages(topic)), None)
        if first is None:
            raise BadInput(f"{path}: topic '{topic}' has no messages; expected one {GC_TYPE}")
        return gc_from_msg(first.msg, f"{path}: topic '{topic}'")
