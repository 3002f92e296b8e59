"""Stages `align`, `gc`, `reproduce`, `refine`: thin adapters between logs and the LfD core
(align.py, gc.py, reproduce.py, refine.py). Imported by cbtools/lfd/stages.py.

Topics: demos `/demos/<name>/ee_pose` -> `/aligned/<name>/ee_pose` (n messages each, message k
of every demo at one log_time) -> `/gc/cylinder` (GeneralizedCylinder) -> `/trajectory/ee_pose`
(+ `/trajectory/gc`, the GC it was sampled in, and `/trajectory/info`) -> refine:
`/trajectory/ee_pose`, `/refine/gc`, `/refine/result`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.lfd import checks as K
from cbtools.lfd import gc_msg as G
from cbtools.lfd.config import AlignConfig, GCConfig, RefineConfig, ReproduceConfig, _text, _vec  # noqa: F401
from cbtools.log import LogReader, read_frame
from cbtools.stage import StageContext, stage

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
            chans = [c for c in r.channels() if c.schema == G.POSE_TYPE]
            matching = set(r.topics(pattern))
            wrong = [c for c in r.channels() if c.topic in matching and c.schema != G.POSE_TYPE]
            if wrong:
                raise BadInput(f"{path}: topic '{wrong[0].topic}' carries {wrong[0].schema}, "
                               f"expected {G.POSE_TYPE} (a {what})")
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


# -------------------------------------------------------------------------------- align


@stage("align", config=AlignConfig, version="1")
def align_stage(ctx: StageContext, cfg: AlignConfig) -> dict:
    from cbtools.lfd.align import align_demos

    d = load_demos(ctx.inputs, cfg.topic)
    try:
        res = align_demos(d.poses, cfg.epsilon, cfg.n, rot_scale=cfg.rot_scale, window=cfg.window,
                          smooth=cfg.smooth, names=d.sources)
    except ValueError as e:
        raise BadInput(str(e)) from None
    t_ref = d.times[res.reference]
    period = max(1, int(round((int(t_ref[-1]) - int(t_ref[0])) / (cfg.n - 1))))
    t = int(t_ref[0]) + period * np.arange(cfg.n, dtype=np.int64)
    with ctx.writer() as w:
        for k in range(cfg.n):  # time order: message k of every demo at one log_time
            for name, demo in zip(d.names, res.aligned):
                w.write(G.aligned_topic(name), G.POSE_TYPE, G.pose_msg(demo[k], d.frame_id, t[k]),
                        log_time_ns=int(t[k]))
    return {"demos": len(d.names), "n": cfg.n, "reference": d.names[res.reference],
            "key_points": int(sum(len(k) for k in res.keypoints)),
            # demos whose RDP key points were capped at n (the most significant kept)
            "key_points_capped": int((res.keypoints_dropped > 0).sum()),
            "key_points_dropped": int(res.keypoints_dropped.sum()),
            "tolerance_mm": round(float(res.tolerance.max()) * 1e3, 3)}


# -------------------------------------------------------------------------------- gc


@stage("gc", config=GCConfig, version="1")
def gc_stage(ctx: StageContext, cfg: GCConfig) -> dict:
    from cbtools.lfd.gc import build_gc

    d = load_demos(ctx.inputs, cfg.topic, "aligned demonstration")
    counts = {len(p) for p in d.poses}
    if len(counts) > 1 or any(not np.array_equal(t, d.times[0]) for t in d.times):
        raise BadInput(f"{', '.join(d.sources)}: not aligned (sample counts "
                       f"{sorted(counts)} or log_times differ); run `cbtools align` first")
    try:
        params = cfg.gc_params()
        from cbtools.lfd.align import validate_demo
        for p, s in zip(d.poses, d.sources):
            validate_demo(p, s, 2)
        gc = build_gc(np.stack(d.poses), params)
    except ValueError as e:
        raise BadInput(str(e)) from None
    t = d.times[0]
    period = int(np.median(np.diff(t))) if len(t) > 1 else 0
    with ctx.writer() as w:
        w.write(G.GC_TOPIC, G.GC_TYPE, G.gc_to_msg(gc, d.frame_id, int(t[0]), period, d.names),
                log_time_ns=int(t[0]))
    return {"demos": len(d.names), "sections": gc.n, "insertion_index": gc.insertion_index,
            "critical": int(len(gc.critical_indices)),
            "min_area_cm2": float(gc.areas[gc.insertion_index] * 1e4)}


def read_gc(path: Path, topic: str = G.GC_TOPIC):
    """(GC, info) of the first GeneralizedCylinder on ``topic`` (or the log's only GC topic);
    BadInput naming the file, topic and field for anything the message gets wrong."""
    with LogReader(path) as r:
        if topic not in r.topics():
            alt = [c.topic for c in r.channels() if c.schema == G.GC_TYPE]
            if not alt:
                r.require(topic, G.GC_TYPE)
            topic = alt[0]
        r.require(topic, G.GC_TYPE)
        first = next(iter(r.messages(topic)), None)
        if first is None:
            raise BadInput(f"{path}: topic '{topic}' has no messages; expected one {G.GC_TYPE}")
        return G.gc_from_msg(first.msg, f"{path}: topic '{topic}'")


# -------------------------------------------------------------------------------- reproduce


def write_trajectory(w, traj: np.ndarray, frame_id: str, t0: int, period: int) -> None:
    for k, row in enumerate(traj):
        t = t0 + k * max(period, 1)
        w.write(G.TRAJECTORY_TOPIC, G.POSE_TYPE, G.pose_msg(row, frame_id, t), log_time_ns=t)


@stage("reproduce", config=ReproduceConfig, version="1")
def reproduce_stage(ctx: StageContext, cfg: ReproduceConfig) -> dict:
    from cbtools.lfd.reproduce import check_start, reproduce_detail, sample_section_point

    if len(ctx.inputs) != 1:
        raise BadInput(f"reproduce takes one GC log, got {len(ctx.inputs)}")
    gc, info = read_gc(ctx.inputs[0])
    rng = np.random.default_rng(ctx.seed)
    start = cfg.start if cfg.start is not None else sample_section_point(gc, 0, rng)
    try:   # up front: a start the robot cannot carry the tile from, or too long a trajectory
        check_start(gc, start, cfg.target, "--start" if cfg.start is not None else "the random start")
        r = reproduce_detail(gc, start, cfg.target, cfg.method, rng, eta_outside=cfg.eta_outside,
                             coplanar_tol=cfg.coplanar_tol, converge=cfg.converge)
    except ValueError as e:
        raise BadInput(f"{ctx.inputs[0]}: {e}") from None
    t0, period = info["stamp_ns"], info["sample_period_ns"]
    summary = {"case": r.case, "method": cfg.method, "waypoints": len(r.trajectory),
               "start_index": r.start_index, "eta": r.eta, "theta": r.theta,
               "start": [float(v) for v in start]}
    with ctx.writer() as w:
        write_trajectory(w, r.trajectory, info["frame_id"], t0, period)
        w.write(G.TRAJECTORY_GC_TOPIC, G.GC_TYPE,
                G.gc_to_msg(r.gc, info["frame_id"], t0, period, info["demo_names"]), log_time_ns=t0)
        w.write(G.TRAJECTORY_INFO_TOPIC, G.STRING_TYPE, {"data": json.dumps(summary)}, log_time_ns=t0)
    return summary


# -------------------------------------------------------------------------------- refine


def _scene(cfg: RefineConfig):
    """(boxes (K, 2, 3), CellSpec or None)."""
    from cbtools.lfd.refine import boxes_array
    from cbtools.sim import ceiling as C

    if cfg.cell_file:
        try:
            data = json.loads(Path(cfg.cell_file).read_text())
        except (OSError, ValueError) as e:  # JSONDecodeError, UnicodeDecodeError
            raise BadInput(f"--cell-file {cfg.cell_file}: {e}") from None
        try:
            if isinstance(data, list):
                boxes = boxes_array([[b["lo"], b["hi"]] for b in data])
                cell = None
            else:
                cell = C.CellSpec.from_dict(data)
                boxes = boxes_array(cell.boxes())
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise BadInput(f"--cell-file {cfg.cell_file}: {type(e).__name__} {e}; expected a CellSpec "
                           "object (target, obstacles with name/lo/hi) or a list of {lo, hi} boxes") from None
        if not np.isfinite(boxes).all() or np.any(boxes[:, 1] < boxes[:, 0]):
            raise BadInput(f"--cell-file {cfg.cell_file}: a box has non-finite corners or lo > hi; "
                           "expected finite lo <= hi")
        return boxes, cell
    else:
        cell = C.site(cfg.cell, cfg.cell_model)
    return boxes_array(cell.boxes()), cell


@stage("refine", config=RefineConfig, version="2")
def refine_stage(ctx: StageContext, cfg: RefineConfig) -> dict:
    from cbtools.lfd.refine import check_collision, landing_for, refine

    if not 1 <= len(ctx.inputs) <= 2:
        raise BadInput(f"refine takes a trajectory log and optionally a demonstration log, got {len(ctx.inputs)}")
    gc, info = read_gc(ctx.inputs[0], G.TRAJECTORY_GC_TOPIC)
    df = read_frame(ctx.inputs[0], G.TRAJECTORY_TOPIC)
    traj = K.checked_poses(df.select(POSE_COLS).to_numpy(), df["log_time"].to_numpy(),
                           f"{ctx.inputs[0]}: topic '{G.TRAJECTORY_TOPIC}'", min_count=2, what="waypoint")
    if len(traj) > K.MAX_WAYPOINTS:
        raise BadInput(f"{ctx.inputs[0]}: topic '{G.TRAJECTORY_TOPIC}' has {len(traj)} waypoints; "
                       f"at most MAX_WAYPOINTS = {K.MAX_WAYPOINTS} are refined")
    boxes, cell = _scene(cfg)
    landing = landing_for(cell)
    new_demo = None
    if check_collision(gc, boxes, traj, margin=cfg.margin, landing=landing).collides:
        if len(ctx.inputs) == 2:
            new_demo = load_demos([ctx.inputs[1]], cfg.demo_topic, min_count=1).poses[0]
        elif cell is not None:
            from cbtools.lfd.collect import refinement_demo

            new_demo = refinement_demo(cell, traj[0, :3], gc.n, cfg.start_spread_m, np.random.default_rng(ctx.seed))
            if new_demo is None:
                raise BadInput(f"cell {cell.target}: the scripted demonstrator found no way in from near the start "
                               f"{np.round(traj[0, :3], 3).tolist()}; give a new demonstration log as the second input")
        else:
            raise BadInput("the trajectory collides: give a new demonstration log as the second input")
    try:
        r = refine(gc, boxes, new_demo, traj, method=cfg.method, epsilon=cfg.epsilon, margin=cfg.margin,
                   landing=landing)
    except ValueError as e:
        raise BadInput(str(e)) from None
    t0, period = info["stamp_ns"], info["sample_period_ns"]
    result = {"refined": r.refined, "rho": None if np.isnan(r.rho) else r.rho,
              "collides_before": r.before.collides, "collides_after": r.after.collides,
              "before": r.before.__dict__, "after": r.after.__dict__, "waypoints": len(r.trajectory)}
    with ctx.writer() as w:
        write_trajectory(w, r.trajectory, info["frame_id"], t0, period)
        names = info["demo_names"] + (["refinement"] if r.refined else [])
        w.write(G.REFINE_GC_TOPIC, G.GC_TYPE, G.gc_to_msg(r.gc, info["frame_id"], t0, period, names),
                log_time_ns=t0)
        w.write(G.REFINE_INFO_TOPIC, G.STRING_TYPE, {"data": json.dumps(result)}, log_time_ns=t0)
    return {k: result[k] for k in ("refined", "rho", "collides_before", "collides_after")}


__all__ = ["AlignConfig", "GCConfig", "ReproduceConfig", "RefineConfig", "load_demos", "read_gc"]
