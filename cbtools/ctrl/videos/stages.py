"""The CTRL data stages (issue 13): render-demos (demonstration videos, Fig 3.22) and make-scenes
(target scenes for the learner). Thin adapters over cbtools.ctrl.videos.scene / render / videos
/ logio; pybullet is imported inside the functions."""

from __future__ import annotations

import time

import numpy as np

from cbtools.ctrl.checks import parse_views
from cbtools.ctrl.videos.config import MakeScenesConfig, RenderDemosConfig
from cbtools.errors import BadInput
from cbtools.stage import StageContext, stage


@stage("render-demos", config=RenderDemosConfig, version="1")
def render_demos_stage(ctx: StageContext, cfg: RenderDemosConfig) -> dict:
    """Demonstration videos: the demonstrations of the input log (PoseStamped tile poses on the
    topics matching --topic; the scene: start = the first position, target = the cell the
    last pose rests in) and --scenes more by the scripted expert in random scenes
    (cbtools.ctrl.videos.scene.random_scene: a target among TRAIN_CELLS, a start near the
    nominal one or in the phase-2 box; the expert checks the tile alone, the robot is not drawn;
    a scene it cannot get into is replaced by another draw). Each video: --frames frames at evenly
    spaced times from the demonstration's first to its last sample, rendered from each of
    --views (cbtools.ctrl.videos.render.VIEWS) at --size px, on /video/<demo>/<view>/image_raw
    (sensor_msgs/Image rgb8) at the frames' times, and its CtrlScene on /video/<demo>/info;
    videos follow each other on the log's clock (VIDEO_GAP_NS apart)."""
    from cbtools.ctrl.videos.logio import VIDEO_GAP_NS, given_demos, write_video
    from cbtools.ctrl.videos.render import Renderer
    from cbtools.ctrl.videos.videos import expert_videos, sample_video

    views = parse_views(cfg.views)
    if len(ctx.inputs) > 1:
        raise BadInput(f"render-demos takes at most one demonstration log, got {len(ctx.inputs)}")
    if not ctx.inputs and cfg.scenes == 0:
        raise BadInput("render-demos has nothing to render: give a demonstration log or --scenes N > 0")
    seed = 0 if ctx.seed is None else ctx.seed
    todo = []                                   # (scene, source, t_ns, poses)
    if ctx.inputs:
        todo += given_demos(ctx.inputs[0], cfg.topic, cfg.cell)
    n_given = len(todo)
    if cfg.scenes:
        rng = np.random.default_rng(seed)
        todo += [(s, "expert", t, p) for s, t, p in expert_videos(cfg.scenes, rng, cfg.cell, ctx.progress)]
    renderer = Renderer(cfg.size, cfg.cell)
    frames, render_s, cursor = 0, 0.0, None
    try:
        with ctx.writer() as w:
            for scene, source, t_ns, poses in ctx.progress(todo, total=len(todo), description="rendering videos"):
                tv, pv = sample_video(t_ns, poses, cfg.frames)
                shift = 0 if cursor is None or tv[0] >= cursor else cursor - int(tv[0])
                tv = tv + shift
                t0 = time.perf_counter()
                by_view = {v: renderer.render_many(pv, scene.target, v) for v in views}
                render_s += time.perf_counter() - t0
                write_video(w, scene.name, scene, tv, by_view, views, cfg.size, source)
                frames += len(tv) * len(views)
                cursor = int(tv[-1]) + VIDEO_GAP_NS
    finally:
        renderer.close()
    return {"videos": len(todo), "given": n_given, "expert": len(todo) - n_given,
            "views": ",".join(views), "size": cfg.size, "frames": frames,
            "frames_per_s": round(frames / render_s, 1) if render_s > 0 else 0.0}


@stage("make-scenes", config=MakeScenesConfig, version="1", inputs="none")
def make_scenes_stage(ctx: StageContext, cfg: MakeScenesConfig) -> dict:
    """--n target scenes of --phase (cbtools.ctrl.videos.scene.phase_scenes): phase 1 cycles the
    three demonstrated cells with starts near the demonstrated ones, phase 2 the ten
    never-demonstrated cells (ceiling.NEW_TARGETS) with starts from
    lfd.experiment.experiment.phase2_starts. Scene s<k>: the
    first frame (the tile level at its start) from each of --views on
    /scene/s<k>/<view>/image_raw and its CtrlScene on /scene/s<k>/info, at log time k s."""
    from cbtools.ctrl.videos.logio import write_scene
    from cbtools.ctrl.videos.render import Renderer
    from cbtools.ctrl.videos.scene import phase_scenes

    views = parse_views(cfg.views)
    rng = np.random.default_rng(0 if ctx.seed is None else ctx.seed)
    scenes = phase_scenes(cfg.phase, cfg.n, rng, cfg.cell)
    renderer = Renderer(cfg.size, cfg.cell)
    try:
        with ctx.writer() as w:
            for k, scene in enumerate(ctx.progress(scenes, total=len(scenes), description="rendering scenes")):
                imgs = {v: renderer.render(scene.start_pose(), scene.target, v) for v in views}
                write_scene(w, k, scene, imgs, views, cfg.size)
    finally:
        renderer.close()
    return {"scenes": len(scenes), "phase": cfg.phase, "cells": len({s.target for s in scenes}),
            "views": ",".join(views), "size": cfg.size}
