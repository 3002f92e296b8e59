"""Stages reproduce and refine: thin adapters between logs and the reproduction core
(reproduce.py: Algorithms 1-3) and the refinement (refine.py: Algorithm 4).

Topics: `/gc/cylinder` (GeneralizedCylinder) -> `/trajectory/ee_pose` (+ `/trajectory/gc`, the
GC it was sampled in, and `/trajectory/info`) -> refine: `/trajectory/ee_pose`, `/refine/gc`,
`/refine/result`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.lfd import checks as K
from cbtools.lfd.demos.logio import POSE_COLS, load_demos
from cbtools.lfd.gc import logio as G
from cbtools.lfd.reproduce.config import RefineConfig, ReproduceConfig
from cbtools.log import read_frame
from cbtools.stage import StageContext, stage


def write_trajectory(w, traj: np.ndarray, frame_id: str, t0: int, period: int) -> None:
    for k, row in enumerate(traj):
        t = t0 + k * max(period, 1)
        w.write(G.TRAJECTORY_TOPIC, G.POSE_TYPE, G.pose_msg(row, frame_id, t), log_time_ns=t)


@stage("reproduce", config=ReproduceConfig, version="1")
def reproduce_stage(ctx: StageContext, cfg: ReproduceConfig) -> dict:
    from cbtools.lfd.reproduce.reproduce import check_start, reproduce_detail, sample_section_point

    if len(ctx.inputs) != 1:
        raise BadInput(f"reproduce takes one GC log, got {len(ctx.inputs)}")
    gc, info = G.read_gc(ctx.inputs[0])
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
    from cbtools.lfd.reproduce.refine import boxes_array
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
    from cbtools.lfd.reproduce.refine import check_collision, landing_for, refine

    if not 1 <= len(ctx.inputs) <= 2:
        raise BadInput(f"refine takes a trajectory log and optionally a demonstration log, got {len(ctx.inputs)}")
    gc, info = G.read_gc(ctx.inputs[0], G.TRAJECTORY_GC_TOPIC)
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
            new_demo = load_demos([ctx.inputs[1]], cfg.demo_topic, min_count=1,
                                  flag="--demo-topic").poses[0]
        elif cell is not None:
            from cbtools.lfd.demos.expert import refinement_demo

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
