"""Stage lfd-experiment: thin adapter between the demonstration logs (and any run-ctrl /
translate logs) and the protocol (cbtools.lfd.experiment.experiment); the report it prints
and writes is cbtools.lfd.experiment.tables.
"""

from __future__ import annotations

from dataclasses import fields

from cbtools.errors import BadInput, CheckFailed
from cbtools.lfd import checks as K
from cbtools.lfd import names as N
from cbtools.lfd.demos.logio import pose_topics, read_poses
from cbtools.lfd.execution.logio import write_results
from cbtools.lfd.experiment.config import ExperimentStageConfig
from cbtools.lfd.experiment.experiment import ExperimentConfig
from cbtools.stage import StageContext, stage


@stage("lfd-experiment", config=ExperimentStageConfig, version="1")
def experiment_stage(ctx: StageContext, cfg: ExperimentStageConfig) -> dict:
    import sys

    from cbtools.lfd.experiment import experiment as X
    from cbtools.lfd.experiment import tables as T

    demos, names, frames = [], [], {}
    ctrl_logs, translation_logs, demo_logs = [], [], []
    for p in ctx.inputs:       # run-ctrl / translate logs add the CTRL rows and Table 3.3
        trials, translations = T.ctrl_kinds(p)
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
    res.results.update(T.read_trials(ctrl_logs))
    res.results = {m: r for m, r in res.results.items() if r}     # --starts 0: no GC rows
    summaries = {m: res.summary(m) for m in res.results}
    table = T.format_table(summaries, cfg.cell)
    translations = T.read_translations(translation_logs)
    if translations:
        table = T.format_table3(translations) + "\n" + table
    print(table, file=sys.stdout, flush=True)
    phase = (dict.fromkeys(X.PHASE1 + X.EXTRA1 + ("ctrl",), "phase1")
             | dict.fromkeys(X.PHASE2 + X.EXTRA2 + ("ctrl_new",), "phase2"))
    paths = {(m, p.index): p.trajectory for m, plans in res.plans.items() for p in plans[: cfg.save_paths]}
    # the gate: GCO, and phase 2 as it ran before the seed's rows split it (GCOT + refinement
    # when refinement runs, GCOT otherwise); every row is reported whatever the gate says
    targets = dict.fromkeys(("gco", "gcot_refined" if cfg.refine else "gcot"), cfg.min_success)
    figures = write_results(ctx, res.results, -1.0, phase, table, paths)
    low = [f"{m} success {figures[f'{m}_success_%']:.1f}% is below --min-success {v:g}%"
           for m, v in targets.items() if v >= 0 and f"{m}_success_%" in figures and figures[f"{m}_success_%"] < v]
    if low:
        raise CheckFailed("; ".join(low))
    return figures
