"""Stages ik and evaluate: thin adapters between logs and the batched IK
(cbtools.lfd.execution.ik) and the pybullet execution and scoring
(cbtools.lfd.execution.evaluate). Topic names live in `cbtools.lfd.names`; the trial results
are written by `cbtools.lfd.execution.logio.write_results`.
"""

from __future__ import annotations

import numpy as np

from cbtools.errors import BadInput
from cbtools.lfd import checks as K
from cbtools.lfd import names as N
from cbtools.lfd.demos.logio import pose_topics, read_poses
from cbtools.lfd.execution.config import EvaluateStageConfig, IKStageConfig
from cbtools.lfd.execution.logio import write_results
from cbtools.log import LogReader, read_frame, stamp
from cbtools.sim import ceiling as C
from cbtools.stage import StageContext, stage


@stage("ik", config=IKStageConfig, version="1")
def ik_stage(ctx: StageContext, cfg: IKStageConfig) -> dict:
    from cbtools.lfd.execution.ik import IKConfig, IKSolver, retime

    jobs = [(p, t) for p in ctx.inputs for t in pose_topics(p, cfg.topic)]
    if not jobs:
        raise BadInput(f"{', '.join(map(str, ctx.inputs))}: no PoseStamped topic matches '{cfg.topic}'")
    # every trajectory read and checked before any IK runs or anything is written
    loaded = {}
    for path, topic in jobs:
        t_ns, poses, _ = read_poses(path, topic)
        loaded[path, topic] = t_ns, K.checked_poses(poses, t_ns, f"{path}: topic '{topic}'", what="waypoint")
    solver = IKSolver(IKConfig(robot=cfg.robot, pos_tol=cfg.pos_tol_mm / 1000, rot_tol_deg=cfg.rot_tol_deg))
    total = bad = far = 0
    where = []
    methods = set()
    for path, _ in jobs:
        with LogReader(path) as r:
            m = ((r.provenance() or {}).get("params") or {}).get("method")
            if m:
                methods.add(str(m))
    with ctx.writer() as w:
        if methods:   # carried on, so that evaluate can label the trials
            w.metadata(N.TRAJECTORY_RECORD, {"method": ",".join(sorted(methods))})
        for path, topic in ctx.progress(jobs, description="ik"):
            t_ns, poses = loaded[path, topic]
            with _one_thread():   # small batched algebra: threads only contend (same answer)
                if cfg.position_only:   # positions of the tile centre (or tool0) drive the solve
                    res = solver.solve(poses, position_only=True,
                                       tcp_z=C.GRIPPER_OFFSET if cfg.frame == "tile" else 0.0)
                else:
                    res = solver.solve(C.tool_from_tile(poses) if cfg.frame == "tile" else poses)
            times = t_ns[0] + np.round(retime(res.q, solver.vmax, cfg.velocity_scale) * 1e9).astype(np.int64)
            vel = np.gradient(res.q, times / 1e9, axis=0) if len(times) > 1 else np.zeros_like(res.q)
            out = N.sibling(topic, N.JOINTS_SUFFIX)
            for k, tn in enumerate(times):
                w.write(out, N.JOINT_TYPE, {"header": {"stamp": stamp(int(tn)), "frame_id": ""},
                                            "name": res.joint_names, "position": res.q[k],
                                            "velocity": vel[k], "effort": []}, log_time_ns=int(tn))
            beyond = res.out_of_reach if res.out_of_reach is not None else np.zeros(len(times), bool)
            for k in res.unreachable_indices:
                why = (f"out of reach (more than {solver.reach + abs(solver.tcp_z):.3f} m from the base)"
                       if beyond[k] else "not converged")
                w.write(N.sibling(topic, N.UNREACHABLE_SUFFIX), N.STRING_TYPE,
                        {"data": f"waypoint {k}: {why}; position error {1000 * res.pos_err[k]:.1f} mm, "
                                 f"orientation error {res.rot_err_deg[k]:.2f} deg"}, log_time_ns=int(times[k]))
            total += len(times)
            bad += len(res.unreachable_indices)
            far += int(beyond.sum())
            if len(res.unreachable_indices):
                where.append(f"{topic} {index_ranges(res.unreachable_indices)}")
    figures = {"trajectories": len(jobs), "waypoints": total, "unreachable": bad}
    if bad:   # why, for the command's warning
        figures.update(out_of_reach=far, not_converged=bad - far,
                       reach_m=round(solver.reach + abs(solver.tcp_z), 3), unreachable_at="; ".join(where))
    return figures


def index_ranges(idx, most: int = 4) -> str:
    """Sorted indices as runs, 'waypoints 0-9, 15, 20-1499' (at most `most` runs, then '...')."""
    idx = np.asarray(idx, int)
    cuts = np.flatnonzero(np.diff(idx) != 1) + 1
    runs = [(int(r[0]), int(r[-1])) for r in np.split(idx, cuts)]
    text = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs[:most])
    more = f" and {len(runs) - most} more run(s)" if len(runs) > most else ""
    return f"waypoint{'s' if len(idx) > 1 else ''} {text}{more}"


class _one_thread:
    """torch on one intra-op thread inside the block (restored after)."""

    def __enter__(self):
        import torch

        self.torch, self.n = torch, torch.get_num_threads()
        torch.set_num_threads(1)

    def __exit__(self, *exc):
        self.torch.set_num_threads(self.n)


# -- evaluate ---------------------------------------------------------------------------------


def _joint_trials(path, topic, cfg: EvaluateStageConfig, joint_names: list[str]):
    """(q (N, dof), reachable (N,) bool, provenance) of one JointState trajectory; the ik
    stage's <prefix>/ik_unreachable messages mark their waypoints (same log_time).

    BadInput (naming the file, topic and log_time) for a message whose joint names or number
    of positions differ from the robot's, a NaN / infinite position, or one outside the
    robot's joint limits (the ik stage never writes those)."""
    from cbtools.sim.robots import joint_limits

    src = f"{path}: topic '{topic}'"
    df = read_frame(path, topic)
    if len(df) == 0:
        raise BadInput(f"{src} has no messages; expected a JointState trajectory")
    times = df["log_time"].to_numpy()
    dof = len(joint_names)
    for k, names in enumerate(df["name"].to_list()):
        if list(names or []) != joint_names:
            raise BadInput(f"{src}: message at log_time {int(times[k])} ns has joints {list(names or [])}; "
                           f"robot {cfg.robot} has {joint_names}")
    rows = [np.asarray(v if v is not None else [], float) for v in df["position"].to_list()]
    for k, v in enumerate(rows):
        if v.shape != (dof,):
            raise BadInput(f"{src}: message at log_time {int(times[k])} ns has {v.size} position(s); "
                           f"expected {dof} (joints {', '.join(joint_names)})")
    q = np.array(rows).reshape(len(rows), dof)
    bad = ~np.isfinite(q)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        raise BadInput(f"{src}: position of joint {joint_names[j]} at log_time {int(times[k])} ns is "
                       f"{q[k, j]}; expected a finite number")
    lo, hi, _ = joint_limits(cfg.robot)
    tol = 1e-6
    out = (q < lo - tol) | (q > hi + tol)
    if out.any():
        k, j = np.argwhere(out)[0]
        raise BadInput(f"{src}: position of joint {joint_names[j]} at log_time {int(times[k])} ns is "
                       f"{q[k, j]:.6g}; expected it within the joint limits [{lo[j]:.6g}, {hi[j]:.6g}]")
    reach = np.ones(len(q), bool)
    with LogReader(path) as r:
        unreach = N.sibling(topic, N.UNREACHABLE_SUFFIX)
        if unreach in r.topics():
            bad_t = np.array([m.log_time_ns for m in r.messages(unreach)])
            reach[np.isin(times, bad_t)] = False
        prov = dict(r.provenance() or {})
        prov.setdefault("params", {})
        carried = r.metadata().get(N.TRAJECTORY_RECORD, {}).get("method")
        if carried and not prov["params"].get("method"):
            prov["params"] = {**prov["params"], "method": carried}
    return q, reach, prov


@stage("evaluate", config=EvaluateStageConfig, version="1")
def evaluate_stage(ctx: StageContext, cfg: EvaluateStageConfig) -> dict:
    from cbtools.lfd.execution import evaluate as E
    from cbtools.lfd.execution.ik import IKConfig, IKSolver
    from cbtools.sim.robots import joint_names

    names = joint_names(cfg.robot)
    jobs = []
    for p in ctx.inputs:
        with LogReader(p) as r:
            jobs += [(p, t) for t in r.topics(cfg.topic) if r.require(t).schema == N.JOINT_TYPE]
    if not jobs:
        raise BadInput(f"{', '.join(map(str, ctx.inputs))}: no JointState topic matches '{cfg.topic}'")
    if len(jobs) > K.MAX_TRIALS:
        raise BadInput(f"{', '.join(map(str, ctx.inputs))}: {len(jobs)} JointState topics match '{cfg.topic}'; "
                       f"evaluate runs at most MAX_TRIALS = {K.MAX_TRIALS} trials")
    fk = IKSolver(IKConfig(robot=cfg.robot))
    trials, methods = [], []
    for _k, (path, topic) in enumerate(jobs):
        q, reach, prov = _joint_trials(path, topic, cfg, names)
        method = cfg.method or str(prov.get("params", {}).get("method", "") or "trial")
        end = C.tile_from_tool(fk.fk(q[-1:]))[0]
        target = K.parse_cells(cfg.target, "--target")[0] if cfg.target else _nearest_cell(end)
        trials.append(E.Trial(method, sum(m == method for m in methods), K.scene(target, cfg.ducts, cfg.cell), q, reach,
                              source=f"{path}: topic '{topic}'"))
        methods.append(method)
    ecfg = E.EvalConfig(robot=cfg.robot, threshold_cm3=cfg.threshold_cm3, processes=cfg.processes,
                        arm=C.ARM_CHECK[cfg.cell])
    try:
        results = E.evaluate_trials(trials, ecfg)
    except E.TrialTooLong as exc:
        raise BadInput(str(exc)) from None
    return write_results(ctx, {m: [r for r in results if r.method == m] for m in dict.fromkeys(methods)},
                         cfg.min_success)


def _nearest_cell(pose: np.ndarray) -> tuple[int, int]:
    """The grid cell under `pose` (clamped to the grid: an unreachable trial may end anywhere)."""
    g = C.CellSpec()
    ix = int(np.clip(np.rint(pose[0] / C.MODULE), *g.cells_x))
    iy = int(np.clip(np.rint(pose[1] / C.MODULE), *g.cells_y))
    return ix, iy
