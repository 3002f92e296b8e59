"""The CTRL learner's stages (issue 13, §3.4.4-3.4.5, §3.6.2): train-policy and run-ctrl.

Adapters only: logs -> scenes, videos, the CTRL model -> `cbtools.ctrl.policy.env` / `policy` /
`reward` -> one output log. Heavy imports (torch, pybullet, sb3) inside the functions.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from itertools import pairwise

import numpy as np

from cbtools.ctrl import names as N
from cbtools.ctrl.policy.config import RunCtrlConfig, TrainPolicyConfig
from cbtools.errors import BadInput
from cbtools.lfd import names as SN
from cbtools.stage import StageContext, stage

MAX_DEMOS = 64
"""Demonstrations whose translations are averaged into a scene's reward context (the first
ones of the videos log: the given demonstrations come first); more only cost time."""
DENSE_M = 0.01
"""run-ctrl: largest tile motion between executed poses, m."""
DENSE_DEG = 1.0
"""run-ctrl: largest tile rotation between executed poses, deg."""


def _stamp(t_ns: int) -> dict:
    return {"sec": int(t_ns // 1_000_000_000), "nanosec": int(t_ns % 1_000_000_000)}


def _load_scenes(path, view: str):
    """(scenes, first frames of `view` (S, H, W, 3) uint8) of a make-scenes log (H1's reader)."""
    from cbtools.ctrl.videos.logio import read_scenes

    pairs = read_scenes(path, [view])
    if not pairs:
        raise BadInput(f"{path}: no scenes (no {N.SCENE_INFO_TOPIC.format(scene='<k>')} messages); "
                       "expected the output of make-scenes")
    for sc, images in pairs:
        if view not in images:
            raise BadInput(f"{path}: scene {sc.name!r} has no {view!r} first frame "
                           f"({N.SCENE_IMAGE_TOPIC.format(scene=sc.name, view=view)}); the policy sees {view!r}")
    sizes = {(im[view].shape[0], im[view].shape[1]) for _, im in pairs}
    if len(sizes) > 1:
        raise BadInput(f"{path}: scenes of different image sizes ({sorted(sizes)}); expected one make-scenes run")
    return [sc for sc, _ in pairs], np.stack([im[view] for _, im in pairs])


def _check_size(path, frames: np.ndarray, scenes, size: int, other, what: str = "policy") -> None:
    if frames.shape[1] != size or frames.shape[2] != size:
        raise BadInput(f"{path}: scene {scenes[0].name!r} images are {frames.shape[1]} px; the {what} "
                       f"{other} was trained with {size} px frames")


def _demo_frames(path, view: str, size: int, model_path) -> np.ndarray:
    """The first MAX_DEMOS demonstration videos of `view`, (D, T, H, W, 3) uint8 (H1's reader)."""
    from cbtools.ctrl.videos.logio import read_videos

    vids = [v.frames[view] for v in read_videos(path, [view])][:MAX_DEMOS]
    if not vids:
        raise BadInput(f"{path}: no demonstration videos of view {view!r} (no "
                       f"{N.VIDEO_TOPIC.format(demo='<demo>', view=view)}); expected the output of render-demos")
    if len({v.shape for v in vids}) > 1:
        raise BadInput(f"{path}: videos of different lengths or sizes; expected one render-demos run")
    if vids[0].shape[1] != size:
        raise BadInput(f"{path}: videos are {vids[0].shape[1]} px; the CTRL model {model_path} was "
                       f"trained with {size} px frames")
    return np.stack(vids)


def _metric(w, metric: str, value: float, t_ns: int) -> None:
    w.write(N.TRAIN_TOPIC.format(metric=metric), N.METRIC_TYPE,
            {"header": {"stamp": _stamp(t_ns), "frame_id": ""}, "name": [metric], "position": [float(value)],
             "velocity": [], "effort": []}, log_time_ns=t_ns)


def _reference(E, scene, frames: int, seed: int) -> np.ndarray:
    """The oracle's reference frames (T, 7) of a scene: the scripted expert's (`env.expert_frames`),
    or the rest pose throughout where the expert finds no way in from that start."""
    try:
        return E.expert_frames(scene, frames, seed)
    except BadInput:
        return np.tile(np.r_[E.rest_center(scene), 0.0, 0.0, 0.0, 1.0], (frames, 1))


# -- train-policy -------------------------------------------------------------------------------


def _train(ctx: StageContext, env, cfg, seed: int, what: str = ""):
    """P.train with its progress: environment steps with the latest mean return (a live bar on
    a terminal, a line every 30 s into a file; see cbtools/pipeline/progress.py)."""
    from cbtools.ctrl.policy import policy as P
    from cbtools.pipeline.progress import Progress, label

    with Progress(label(ctx.spec.name, what and f"{what} steps", "step"), total=cfg.timesteps,
                  unit="step", quiet=ctx.quiet) as bar:
        def tick(timesteps: int, row: dict) -> None:
            bar.update(max(0, min(timesteps, cfg.timesteps) - bar.done))
            if row:
                bar.set_postfix(mean_return=row["mean_return"], final_distance_m=row["final_distance_m"])

        return P.train(env, cfg, seed, on_rollout=tick)


@stage("train-policy", config=TrainPolicyConfig, version="1")
def train_policy_stage(ctx: StageContext, cfg: TrainPolicyConfig) -> dict:
    import torch

    from cbtools.ctrl.policy import env as E
    from cbtools.ctrl.policy import policy as P
    from cbtools.model_log import read_model, write_model

    if len(ctx.inputs) != 3:
        raise BadInput(f"train-policy takes a CTRL model log, a videos log and a scenes log, got "
                       f"{len(ctx.inputs)} inputs")
    model_path, videos_path, scenes_path = ctx.inputs
    model = read_model(model_path, N.MODEL_KIND, "train-policy")
    ctrl = model.build()
    size = int(model.arch.get("size", 48))
    scenes, frames = _load_scenes(scenes_path, cfg.view)
    _check_size(scenes_path, frames, scenes, size, model_path, "CTRL model")
    if cfg.max_scenes:
        scenes, frames = scenes[:cfg.max_scenes], frames[:cfg.max_scenes]
    demo = _demo_frames(videos_path, cfg.view, size, model_path)           # (D, T, H, W, 3) uint8
    env_cfg = E.EnvConfig(frames=int(demo.shape[1]))
    renderer = None
    t0 = time.perf_counter()
    if cfg.reward == "translated":
        from cbtools.ctrl.policy.reward import TranslatedReward
        from cbtools.ctrl.translation.model import translated_context
        from cbtools.ctrl.videos.render import Renderer

        torch.set_num_threads(cfg.threads)
        contexts = [translated_context(ctrl, demo, frames[k]) for k in range(len(scenes))]
        cells = {s.cell for s in scenes}
        if len(cells) > 1:
            raise BadInput(f"{scenes_path}: scenes of cell models {sorted(cells)}; train-policy needs one")
        renderer = Renderer(size=size, cell=scenes[0].cell)

        def make_reward(idx):
            return TranslatedReward(ctrl, [contexts[k] for k in idx], renderer,
                                    [scenes[k].target for k in idx], cfg.view, cfg.alpha)
    else:   # the noise-free analogue of the translated reward: the expert's frames of each scene
        refs = [_reference(E, sc, env_cfg.frames, (ctx.seed or 0) * 100_003 + k) for k, sc in enumerate(scenes)]

        def make_reward(idx):
            return E.oracle_reward([scenes[k] for k in idx], env_cfg.frames, [refs[k] for k in idx])
    figures: dict = {"scenes": len(scenes)}
    try:
        if cfg.mode == "conditioned":
            if cfg.reward == "translated":
                raw = P.raw_context(ctrl, frames)
                mean = raw.mean(0)
                std = raw.std(0) + 1e-3 if len(raw) > 1 else np.ones(raw.shape[1])
                ctx_vec = ((raw - mean) / std).astype(np.float32)
                context = "ctrl"
            else:
                ctx_vec, context = E.target_contexts(scenes), "target"
            env = E.TileEnv(scenes, make_reward(range(len(scenes))), ctx_vec, env_cfg)
            net, stats = _train(ctx, env, cfg, ctx.seed or 0)
            env.close()
            runs = [("", stats)]
            if context == "ctrl":
                full = P.PolicyNet(**{**net.arch, "ctx_size": size, "ctx_z": int(model.arch.get("z", 100)),
                                      "ctx_batch_norm": int(model.arch.get("batch_norm", 0))})
                full.heads.load_state_dict(net.heads.state_dict())
                full.ctrl.load_state_dict(ctrl.state_dict())
                full.ctx_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
                full.ctx_std.copy_(torch.as_tensor(std, dtype=torch.float32))
                net = full
        else:
            context, runs, heads = "none", [], []
            for k, sc in enumerate(scenes):
                env = E.TileEnv([sc], make_reward([k]), None, env_cfg)
                one, stats = _train(ctx, env, cfg, (ctx.seed or 0) + k, f"scene {k + 1}/{len(scenes)}")
                env.close()
                heads.append(one)
                runs.append((f"{sc.name}_", stats))
            net = P.PolicyNet(**{**heads[0].arch, "heads": len(heads)})
            for k, h in enumerate(heads):
                net.heads[k].load_state_dict(h.heads[0].state_dict())
    finally:
        if renderer is not None:
            renderer.close()
    seconds = time.perf_counter() - t0
    extra = {"mode": cfg.mode, "reward": cfg.reward, "context": context, "view": cfg.view, "size": size,
             "cell": scenes[0].cell, "env": asdict(env_cfg), "scenes": [s.name for s in scenes],
             "targets": [list(s.target) for s in scenes],
             "starts": [np.asarray(s.start, float).tolist() for s in scenes],
             "model": str(model_path)}
    with ctx.writer() as w:
        t = 0
        for prefix, stats in runs:
            for row in stats.history:
                t += 1_000_000
                for m in ("timesteps", "mean_return", "final_distance_m", "success"):
                    _metric(w, prefix + m, row[m], t)
        write_model(w, N.POLICY_KIND, net.arch, net.state_dict(), extra)
    steps = sum(s.history[-1]["timesteps"] for _, s in runs if s.history)
    last = [s.history[-1] for _, s in runs if s.history]
    trpo_s = sum(s.seconds for _, s in runs)
    figures.update({"timesteps": steps, "steps_per_s": round(steps / trpo_s, 1) if trpo_s else None,
                    "seconds": round(seconds, 1)})
    if last:
        figures.update({"final_mean_return": round(float(np.mean([r["mean_return"] for r in last])), 4),
                        "final_distance_m": round(float(np.mean([r["final_distance_m"] for r in last])), 4),
                        "final_success": round(float(np.mean([r["success"] for r in last])), 3)})
    return figures


# -- run-ctrl -----------------------------------------------------------------------------------


def densify(poses: np.ndarray, step_m: float = DENSE_M, step_deg: float = DENSE_DEG) -> np.ndarray:
    """Tile poses (N, 7) -> (M, 7) with at most `step_m` of motion and `step_deg` of rotation
    between consecutive poses (position lerp, quaternion slerp); repeated poses dropped."""
    from scipy.spatial.transform import Rotation, Slerp

    out = [poses[0]]
    for a, b in pairwise(poses):
        ang = np.degrees((Rotation.from_quat(b[3:]) * Rotation.from_quat(a[3:]).inv()).magnitude())
        n = int(max(np.ceil(np.linalg.norm(b[:3] - a[:3]) / step_m), np.ceil(ang / step_deg)))
        if n == 0:
            continue
        s = np.arange(1, n + 1) / n
        pos = a[:3] + s[:, None] * (b[:3] - a[:3])
        q = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([a[3:], b[3:]])))(s).as_quat()
        out.extend(np.c_[pos, q])
    return np.array(out)


def execute(net, scenes, contexts, heads, env_cfg, threshold_cm3: float = 30.0, processes: int = 1,
            source: str = "scenes") -> tuple[list, list, list]:
    """Roll the policy out deterministically in each scene (head heads[k] in scene k), densify the
    executed tile poses, solve the batched IK of tool0 (`cbtools.lfd.execution.ik`) and execute and
    score them like every other method (`cbtools.lfd.execution.evaluate.evaluate_trials`, the
    cell's arm check).
    Returns (TrialResult per scene, executed frame poses (T, 7) per scene, dense paths (M, 7))."""
    from cbtools.ctrl.policy import env as E
    from cbtools.ctrl.policy.policy import rollout
    from cbtools.lfd.execution import evaluate as EV
    from cbtools.lfd.execution.ik import IKConfig, IKSolver
    from cbtools.sim import ceiling as C

    env = E.TileEnv(scenes, lambda *a: 0.0, contexts, env_cfg)
    paths, executed = [], []
    try:
        for k in range(len(scenes)):
            poses, _, _ = rollout(net, env, k, heads[k])
            executed.append(poses)
            paths.append(densify(poses))
    finally:
        env.close()
    solver = IKSolver(IKConfig(robot=env_cfg.robot))
    trials = []
    for k, sc in enumerate(scenes):
        res = solver.solve(C.tool_from_tile(paths[k])[None])[0]
        trials.append(EV.Trial(SN.CTRL_METHOD.get(sc.phase, "ctrl"), k, E.cell_of(sc), res.q, res.reachable,
                               np.asarray(sc.start, float), source=f"{source}: scene '{sc.name}'"))
    results: list = [None] * len(trials)
    for cell in sorted({s.cell for s in scenes}):
        idx = [k for k, s in enumerate(scenes) if s.cell == cell]
        ecfg = EV.EvalConfig(robot=env_cfg.robot, threshold_cm3=threshold_cm3, arm=C.ARM_CHECK[cell],
                             processes=processes)
        for k, r in zip(idx, EV.evaluate_trials([trials[k] for k in idx], ecfg)):
            results[k] = r
    return results, executed, paths


@stage("run-ctrl", config=RunCtrlConfig, version="1")
def run_ctrl_stage(ctx: StageContext, cfg: RunCtrlConfig) -> dict:
    import torch

    from cbtools.ctrl.policy import env as E
    from cbtools.lfd.demos.logio import pose_msg
    from cbtools.lfd.execution import evaluate as EV
    from cbtools.lfd.execution.logio import SUMMARY_FIELDS
    from cbtools.model_log import read_model
    from cbtools.pose.messages import rgb_message

    if len(ctx.inputs) != 2:
        raise BadInput(f"run-ctrl takes a policy log and a scenes log, got {len(ctx.inputs)} inputs")
    policy_path, scenes_path = ctx.inputs
    pol = read_model(policy_path, N.POLICY_KIND, "run-ctrl")
    extra = pol.extra
    size, view = int(extra.get("size", 48)), str(extra.get("view", "iso"))
    scenes, frames = _load_scenes(scenes_path, view)
    _check_size(scenes_path, frames, scenes, size, policy_path)
    net = pol.build()
    torch.set_num_threads(1)
    if extra.get("mode") == "per-scene":
        trained = [(str(n), tuple(t), np.asarray(p, float)) for n, t, p in
                   zip(extra.get("scenes", []), extra.get("targets", []), extra.get("starts", []))]

        def head_of(sc):
            for i, (n, t, p) in enumerate(trained):
                if n == sc.name and t == tuple(sc.target) and np.allclose(p, sc.start, atol=1e-6):
                    return i
            return -1

        heads = [head_of(sc) for sc in scenes]
        if min(heads) < 0:
            bad = scenes[heads.index(-1)]
            raise BadInput(f"{scenes_path}: scene '{bad.name}' (cell {tuple(bad.target)}) is not one the "
                           f"per-scene policy {policy_path} was trained on ({len(trained)} scenes); run a "
                           "conditioned policy on new scenes")
    else:
        heads = [0] * len(scenes)
    context = extra.get("context", "none")
    ctx_vec = (net.context(frames) if context == "ctrl" else
               E.target_contexts(scenes) if context == "target" else None)
    known = set(E.EnvConfig.__dataclass_fields__)
    env_cfg = E.EnvConfig(**{k: v for k, v in dict(extra.get("env", {})).items() if k in known})
    results, executed, paths = execute(net, scenes, ctx_vec, heads, env_cfg, cfg.threshold_cm3, cfg.processes,
                                       str(scenes_path))
    by_method: dict[str, list] = {}
    for r in results:
        by_method.setdefault(r.method, []).append(r)
    for rs in by_method.values():        # trial numbers within each method
        for i, r in enumerate(rs):
            r.trial = i
    figures: dict = {}
    renderer = None
    if cfg.frames:
        from cbtools.ctrl.videos.render import Renderer
    with ctx.writer() as w:
        t = 0
        for k, (sc, r) in enumerate(zip(scenes, results)):
            t += 1_000_000_000
            w.write(SN.TRIAL_TOPIC.format(method=r.method), SN.TRIAL_TYPE, r.to_msg(_stamp(t)), log_time_ns=t)
            topic = N.TILE_PATH_TOPIC.format(scene=sc.name)
            for i, p in enumerate(paths[k]):
                w.write(topic, N.POSE_TYPE, pose_msg(t + i * 1_000_000, p), log_time_ns=t + i * 1_000_000)
            if cfg.frames:
                if renderer is None or renderer.cell != sc.cell:
                    if renderer is not None:
                        renderer.close()
                    renderer = Renderer(size=size, cell=sc.cell)
                view_name = "iso"
                imgs = renderer.render_many(executed[k], tuple(sc.target), view_name)
                topic = N.EXECUTED_TOPIC.format(scene=sc.name, view=view_name)
                for i, img in enumerate(imgs):
                    ti = t + i * 10_000_000
                    _, _, msg = rgb_message(img, ti)
                    msg["header"]["frame_id"] = f"{view_name}_camera_optical"
                    w.write(topic, N.IMAGE_TYPE, msg, log_time_ns=ti)
        if renderer is not None:
            renderer.close()
        for method, rs in by_method.items():
            s = EV.summarize(rs)
            t += 1_000_000_000
            w.write(SN.SUMMARY_TOPIC.format(method=method), SN.SUMMARY_TYPE,
                    {"header": {"stamp": _stamp(t), "frame_id": SN.WORLD_FRAME}, "method": method,
                     "phase": "phase1" if method == "ctrl" else "phase2", **{f: s[f] for f in SUMMARY_FIELDS}},
                    log_time_ns=t)
            figures[f"{method}_success_%"] = round(100 * s["success_rate"], 1)
            figures[f"{method}_trials"] = s["trials"]
    return figures
