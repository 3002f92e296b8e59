"""Twin stages: twin-run (record a virtual + physical session), twin-analyze (one log),
twin-report (the paper's Tables 4.1-4.4 over many logs)."""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from cbtools.errors import BadInput
from cbtools.params import param
from cbtools.stage import StageContext, stage
from cbtools.twin import constants as C
from cbtools.twin.config import TwinAnalyzeConfig, TwinRunConfig


def _log_plan(ctx: StageContext, cfg: TwinRunConfig, ch, dt: float) -> np.ndarray:
    from cbtools.log import LogReader
    from cbtools.twin.planner import resample

    if len(ctx.inputs) != 1:
        raise BadInput("twin-run: --trajectory log needs exactly one input log")
    path = ctx.inputs[0]
    with LogReader(path) as r:
        if cfg.trajectory_topic:
            r.require(cfg.trajectory_topic, "sensor_msgs/msg/JointState")
            topic = cfg.trajectory_topic
        else:
            js = [c.topic for c in r.channels() if c.schema == "sensor_msgs/msg/JointState"]
            if len(js) != 1:
                raise BadInput(f"{path}: has {len(js)} JointState topics ({', '.join(js) or 'none'}); "
                               "name one with --trajectory-topic")
            topic = js[0]
    from cbtools.twin.logio import read_joint_topic

    t_ns, names, pos = read_joint_topic(path, topic, min_messages=2)
    t = (t_ns - t_ns[0]) * 1e-9
    if t[-1] <= 0:
        raise BadInput(f"{path}: {topic} messages all have one log time; expected a timed joint stream to replay")
    ticks = int(t[-1] / dt) + 1
    if ticks > C.MAX_TICKS:
        raise BadInput(f"{path}: {topic} spans {t[-1]:.6g} s, {ticks} commands at {1 / dt:g} Hz; "
                       f"one run sends at most {C.MAX_TICKS:,}")
    q = np.tile(ch.home, (len(t), 1))
    for i, n in enumerate(names):
        q[:, C.FRAME_JOINTS.index(n)] = pos[:, i]
    return resample(t, q, dt)


def build_plan(ctx: StageContext, cfg: TwinRunConfig, ch) -> tuple[np.ndarray, list[tuple[str, int, int]]]:
    """The plan (N, 7) and its segments (name, first index, end index): the trajectory runs."""
    from cbtools.twin.planner import EXPERIMENTS, experiment_segments, segment_bounds

    dt = 1.0 / cfg.effective_rate
    if cfg.trajectory == "log":
        plan = _log_plan(ctx, cfg, ch, dt)
        segments = [("log", 0, len(plan))]
    elif cfg.trajectory not in EXPERIMENTS:
        raise BadInput(f"twin-run: trajectory '{cfg.trajectory}' is not one of {', '.join(EXPERIMENTS)} or a log")
    else:
        parts = experiment_segments(ch, cfg.trajectory, dt, seed=ctx.seed or 0, n_goals=cfg.n_goals,
                                    cartesian_speed_m_s=cfg.cartesian_speed)
        plan = np.concatenate([p for _, p in parts])
        segments = segment_bounds(parts)
    passes = cfg.repeat or (1 if cfg.duration == 0 else 0)
    if passes and len(plan) * passes > C.MAX_TICKS:
        raise BadInput(f"twin-run: trajectory {cfg.trajectory} at {cfg.effective_rate:g} Hz is {len(plan)} "
                       f"commands{f' x {passes} passes' if passes > 1 else ''}; one run sends at most "
                       f"{C.MAX_TICKS:,} (lower --rate, --repeat or --n-goals)")
    return plan, segments


@stage("twin-run", config=TwinRunConfig, version="2")
def twin_run(ctx: StageContext, cfg: TwinRunConfig) -> dict:
    from cbtools.twin.analysis import latency_stats
    from cbtools.twin.kinematics import chain
    from cbtools.twin.logio import clocks, write_recording
    from cbtools.twin.runner import run_session

    ch = chain(cfg.robot)
    plan, segments = build_plan(ctx, cfg, ch)
    mono0, wall0 = clocks()
    rec = run_session(cfg, plan, segments=segments)
    with ctx.writer() as w:
        write_recording(w, rec, cfg, ch, mono0, wall0)
    s = rec.stats
    figures = {"commands": s["commands_sent"], "states": s["states_received"],
               "pca_triggers": s["pca_triggers"], "malformed": s["malformed_state"] + s["malformed_command"]}
    for d, key in ((C.DIR_COMMAND, "oneway_p99_ms"), (C.DIR_ROUNDTRIP, "roundtrip_p99_ms")):
        if d in rec.latency and len(rec.latency[d]):
            figures[key] = latency_stats(rec.latency[d][:, 1], rec.latency[d][:, 2])["p99"]
    if C.DIR_COMMAND in rec.latency:
        figures["lost_commands"] = s["commands_sent"] - int(np.unique(rec.latency[C.DIR_COMMAND][:, 0]).size)
    return figures


def _write_json(ctx: StageContext, topic: str, obj, t_ns: int) -> None:
    with ctx.writer() as w:
        w.write(topic, "std_msgs/msg/String", {"data": json.dumps(obj, sort_keys=True)}, t_ns)


@stage("twin-analyze", config=TwinAnalyzeConfig, version="2")
def twin_analyze(ctx: StageContext, cfg: TwinAnalyzeConfig) -> dict:
    from cbtools.twin.logio import load_run
    from cbtools.twin.report import render_single

    if len(ctx.inputs) != 1:
        raise BadInput("twin-analyze takes exactly one log")
    run = load_run(ctx.inputs[0])
    res = _analyze(run, cfg)
    _write_json(ctx, "/twin/analysis", res, int(run.physical.t_ns[-1]))
    return {"lag_ms": res["lag_ms"], "lost": res["messages"]["lost"], "report": render_single(res)}


def _analyze(run, cfg: TwinAnalyzeConfig) -> dict:
    from cbtools.twin.report import analyze_run

    try:
        return analyze_run(run, lag_compensation=cfg.lag_compensation, max_lag_s=cfg.max_lag_s,
                           reach_tol=cfg.reach_tol_rad)
    except ValueError as e:
        raise BadInput(f"{run.path}: {e}") from None


@dataclass(frozen=True)
class TwinReportConfig:
    lag_compensation: bool = False
    """Also give Tables 4.2-4.4 after removing the estimated lag, as labelled extra tables (default: the
    seed's definition only)."""
    max_lag_s: float = 1.0
    """Largest lag searched, seconds."""
    reach_tol_rad: float = param(0.001, min=0, min_exclusive=True, max=1.0,
                                 help="VtoP time stops when a physical state reports the commanded pose "
                                      "reached: every joint within this, rad (E1: the same number in m).")

    def __post_init__(self) -> None:
        TwinAnalyzeConfig(self.lag_compensation, self.max_lag_s, self.reach_tol_rad)   # the same checks


@stage("twin-report", config=TwinReportConfig, version="2")
def twin_report(ctx: StageContext, cfg: TwinReportConfig) -> dict:
    from cbtools.twin.logio import load_run
    from cbtools.twin.report import render_tables

    if not ctx.inputs:
        raise BadInput("twin-report needs the logs of twin-run stages as inputs")
    acfg = TwinAnalyzeConfig(cfg.lag_compensation, cfg.max_lag_s, cfg.reach_tol_rad)
    results = []
    last = 0
    for p in ctx.inputs:
        run = load_run(p)
        res = _analyze(run, acfg)
        res["log"] = str(p)
        results.append(res)
        last = max(last, int(run.physical.t_ns[-1]))
    _write_json(ctx, "/twin/report", results, last)
    lost = sum(r["messages"]["lost"] for r in results)
    return {"runs": len(results), "lost": lost, "report": render_tables(results, cfg.lag_compensation)}
