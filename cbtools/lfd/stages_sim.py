"""Stages of the simulated LfD cell: collect-demos, ik, evaluate, lfd-experiment.

Adapters only: logs -> arrays -> the pure functions of collect / ik / evaluate / experiment
-> one output log. Topic names live in `cbtools.lfd.sim_names`.
"""

from __future__ import annotations

import json
from dataclasses import fields

import numpy as np

from cbtools.errors import BadInput, CheckFailed
from cbtools.lfd import checks as K
from cbtools.lfd import sim_names as N
from cbtools.lfd.config import (  # noqa: F401
    TILE_VOLUME_CM3, CollectConfig, EvaluateStageConfig, ExperimentStageConfig, IKStageConfig,
    _min_success, _robot, _start, parse_cells)
from cbtools.lfd.experiment import ExperimentConfig
from cbtools.log import LogReader, read_frame, stamp
from cbtools.sim import ceiling as C
from cbtools.stage import StageContext, stage


def _scene(target, ducts: bool, cell: str = "simple") -> C.CellSpec:
    try:
        return C.site(target, cell) if ducts else C.CellSpec(target=tuple(target), webs=cell == "realistic")
    except ValueError as exc:
        raise BadInput(f"--target: {exc}") from None


def pose_msg(t_ns: int, p: np.ndarray) -> dict:
    return {"header": {"stamp": stamp(int(t_ns)), "frame_id": N.WORLD_FRAME},
            "pose": {"position": dict(zip("xyz", map(float, p[:3]))),
                     "orientation": dict(zip("xyzw", map(float, p[3:7])))}}


def read_poses(path, topic: str) -> tuple[np.ndarray, np.ndarray, str]:
    """(t_ns (N,), poses (N, 7), frame_id) of a PoseStamped topic."""
    df = read_frame(path, topic)
    cols = [f"pose_position_{a}" for a in "xyz"] + [f"pose_orientation_{a}" for a in "xyzw"]
    frames = df["header_frame_id"].unique().to_list()
    return df["log_time"].to_numpy().astype(np.int64), df.select(cols).to_numpy().astype(float), ",".join(frames)


def pose_topics(path, pattern: str) -> list[str]:
    with LogReader(path) as r:
        return [t for t in r.topics(pattern) if r.require(t).schema == N.POSE_TYPE]


# -- collect-demos ----------------------------------------------------------------------------


@stage("collect-demos", config=CollectConfig, version="1", inputs="none")
def collect_stage(ctx: StageContext, cfg: CollectConfig) -> dict:
    from cbtools.lfd.collect import ExpertStyle, expert_demo, nominal_start

    style = ExpertStyle(pos_noise_m=cfg.pos_noise_mm / 1000, rot_noise_deg=cfg.rot_noise_deg,
                        samples=(cfg.samples_min, cfg.samples_max), rot_drift_deg=C.ROT_DRIFT_DEG[cfg.cell])
    start = _start(cfg.start) if cfg.start else None
    rng = np.random.default_rng(ctx.seed if ctx.seed is not None else 0)
    demos, t0 = [], 0
    for target in parse_cells(cfg.targets):
        cell = _scene(target, cfg.ducts, cfg.cell)
        for k in range(cfg.per_target):
            s = start if start is not None else nominal_start(cell) + rng.normal(0.0, style.start_spread_m, 3)
            name = f"cell{target[0]}_{target[1]}_{k}".replace("-", "m")
            d = expert_demo(cell, s, rng, style, name=name, t0_ns=t0)
            demos.append(d)
            t0 = int(d.t_ns[-1]) + 5_000_000_000
    with ctx.writer() as w:
        for d in ctx.progress(demos, description="writing demonstrations"):
            topic = N.DEMO_TOPIC.format(name=d.name)
            for tn, p in zip(d.t_ns, d.poses):
                w.write(topic, N.POSE_TYPE, pose_msg(tn, p), log_time_ns=int(tn))
        w.metadata(N.SCENE_RECORD, {d.name: json.dumps(_scene(d.target, cfg.ducts, cfg.cell).to_dict()) for d in demos})
    counts = [len(d.t_ns) for d in demos]
    return {"demos": len(demos), "samples": f"{min(counts)}-{max(counts)}"}


# -- ik ---------------------------------------------------------------------------------------


@stage("ik", config=IKStageConfig, version="1")
def ik_stage(ctx: StageContext, cfg: IKStageConfig) -> dict:
    from cbtools.lfd.ik import IKConfig, IKSolver, retime

    jobs = [(p, t) for p in ctx.inputs for t in pose_topics(p, cfg.topic)]
    if not jobs:
        raise BadInput(f"{', '.join(map(str, ctx.inputs))}: no PoseStamped topic matches '{cfg.topic}'")
    # every trajectory read and checked before any IK runs or anything is written
    loaded = {}
    for path, topic in jobs:
        t_ns, poses, _ = read_poses(path, topic)
        loaded[path, topic] = t_ns, K.checked_poses(poses, t_ns, f"{path}: topic '{topic}'", what="waypoint")
    solver = IKSolver(IKConfig(robot=cfg.robot, pos_tol=cfg.pos_tol_mm / 1000, rot_tol_deg=cfg.rot_tol_deg))
    total = bad = 0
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
            for k in res.unreachable_indices:
                w.write(N.sibling(topic, N.UNREACHABLE_SUFFIX), N.STRING_TYPE,
                        {"data": f"waypoint {k}: position error {1000 * res.pos_err[k]:.1f} mm, "
                                 f"orientation error {res.rot_err_deg[k]:.2f} deg"}, log_time_ns=int(times[k]))
            total += len(times)
            bad += len(res.unreachable_indices)
    return {"trajectories": len(jobs), "waypoints": total, "unreachable": bad}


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
    from cbtools.lfd import evaluate as E
    from cbtools.lfd.ik import IKConfig, IKSolver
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
    for k, (path, topic) in enumerate(jobs):
        q, reach, prov = _joint_trials(path, topic, cfg, names)
        method = cfg.method or str(prov.get("params", {}).get("method", "") or "trial")
        end = C.tile_from_tool(fk.fk(q[-1:]))[0]
        target = parse_cells(cfg.target, "--target")[0] if cfg.target else _nearest_cell(end)
        trials.append(E.Trial(method, sum(m == method for m in methods), _scene(target, cfg.ducts, cfg.cell), q, reach,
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


def write_results(ctx: StageContext, by_method: dict, min_success: float = -1.0, phase: dict | None = None,
                  table: str = "", paths: dict | None = None) -> dict:
    """TrialResult per trial + TrialSummary per method (+ the table, + a few trial paths)."""
    from cbtools.lfd import evaluate as E

    figures, t = {}, 0
    with ctx.writer() as w:
        for method, results in by_method.items():
            for r in results:
                t += 1_000_000_000
                w.write(N.TRIAL_TOPIC.format(method=method), N.TRIAL_TYPE, r.to_msg(stamp(t)), log_time_ns=t)
            s = E.summarize(results)
            t += 1_000_000_000
            w.write(N.SUMMARY_TOPIC.format(method=method), N.SUMMARY_TYPE,
                    {"header": {"stamp": stamp(t), "frame_id": N.WORLD_FRAME}, "method": method,
                     "phase": (phase or {}).get(method, ""), **{f: s[f] for f in _SUMMARY_FIELDS}},
                    log_time_ns=t)
            figures[f"{method}_success_%"] = round(100 * s["success_rate"], 1)
            if s["refined"]:
                figures[f"{method}_refined"] = s["refined"]
        for (method, index), traj in (paths or {}).items():
            topic = N.TRIAL_PATH_TOPIC.format(method=method, index=index)
            for k, p in enumerate(traj):
                w.write(topic, N.POSE_TYPE, pose_msg(t + k * 10_000_000, p), log_time_ns=t + k * 10_000_000)
        if table:
            w.write(N.TABLE_TOPIC, N.STRING_TYPE, {"data": table}, log_time_ns=t + 1)
    low = {m: v for m, v in figures.items() if m.endswith("_success_%") and 0 <= min_success and v < min_success}
    if low:
        raise CheckFailed(", ".join(f"{m[:-10]} success {v:.1f}% is below --min-success {min_success:g}%"
                                    for m, v in low.items()))
    return figures


_SUMMARY_FIELDS = ("trials", "successes", "success_rate", "collisions", "arm_collisions", "threshold", "unreachable", "refined",
                   "mean_non_overlap_cm3")


# -- lfd-experiment ---------------------------------------------------------------------------


@stage("lfd-experiment", config=ExperimentStageConfig, version="1")
def experiment_stage(ctx: StageContext, cfg: ExperimentStageConfig) -> dict:
    import sys

    from cbtools.lfd import experiment as X

    from cbtools.ctrl import tables as CT

    demos, names, frames = [], [], {}
    ctrl_logs, translation_logs, demo_logs = [], [], []
    for p in ctx.inputs:       # run-ctrl / translate logs add the CTRL rows and Table 3.3
        trials, translations = CT.ctrl_kinds(p)
        if trials:
            ctrl_logs.append(p)
        if translations:
            translation_logs.append(p)
        if not (trials or translations):
            demo_logs.append(p)
    for p in demo_logs:
        for t in pose_topics(p, cfg.topic):
            t_ns, poses, frame = read_poses(p, t)
            K.checked_poses(poses, t_ns, f"{p}: topic '{t}'", min_count=2)   # BadInput: NaN, zero quaternion
            demos.append(poses)
            names.append(f"{p.name}:{t}")
            frames.setdefault(frame, names[-1])
    if len(frames) > 1:
        raise BadInput("demonstrations are in different frames: "
                       + "; ".join(f"'{f}' ({n})" for f, n in frames.items()) + f"; expected all in '{N.WORLD_FRAME}'")
    if len(demos) < 2:
        raise BadInput(f"{', '.join(map(str, ctx.inputs))}: need at least two demonstrations on "
                       f"'{cfg.topic}', found {len(demos)}")
    xcfg = ExperimentConfig(**{f.name: getattr(cfg, f.name) for f in fields(ExperimentConfig)})
    try:
        res = X.run_experiment(demos, xcfg, seed=ctx.seed if ctx.seed is not None else 0, names=names)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    res.results.update(CT.read_trials(ctrl_logs))
    res.results = {m: r for m, r in res.results.items() if r}     # --starts 0: no GC rows
    summaries = {m: res.summary(m) for m in res.results}
    table = X.format_table(summaries, cfg.cell)
    translations = CT.read_translations(translation_logs)
    if translations:
        from cbtools.ctrl.translate import format_table3

        table = format_table3(translations) + "\n" + table
    print(table, file=sys.stdout, flush=True)
    phase = ({m: "phase1" for m in X.PHASE1 + X.EXTRA1 + ("ctrl",)}
             | {m: "phase2" for m in X.PHASE2 + X.EXTRA2 + ("ctrl_new",)})
    paths = {(m, p.index): p.trajectory for m, plans in res.plans.items() for p in plans[: cfg.save_paths]}
    # the gate: GCO, and phase 2 as it ran before the seed's rows split it (GCOT + refinement
    # when refinement runs, GCOT otherwise); every row is reported whatever the gate says
    targets = {m: cfg.min_success for m in ("gco", "gcot_refined" if cfg.refine else "gcot")}
    figures = write_results(ctx, res.results, -1.0, phase, table, paths)
    low = [f"{m} success {figures[f'{m}_success_%']:.1f}% is below --min-success {v:g}%"
           for m, v in targets.items() if v >= 0 and f"{m}_success_%" in figures and figures[f"{m}_success_%"] < v]
    if low:
        raise CheckFailed("; ".join(low))
    return figures
