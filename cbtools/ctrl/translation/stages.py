"""The CTRL model stages (issue 13, §3.4.2-3.4.3, §3.6.1-3.6.2): train-ctrl and translate.

Adapters only: logs -> `cbtools.ctrl.translation.model` / `cbtools.ctrl.translation.translate`
-> one output log. Heavy imports (torch) inside the functions.
"""

from __future__ import annotations

import math

from cbtools.ctrl import names as N
from cbtools.ctrl.translation.config import TrainCtrlConfig, TranslateConfig
from cbtools.errors import BadInput
from cbtools.stage import StageContext, stage

ITERATION_NS = 1_000_000
"""train-ctrl's learning curve: iteration i at log time i x 1 ms."""
METRICS = ("loss", "trans", "rec", "align", "val_loss", "val_trans", "val_rec", "val_align")


def _metric(w, metric: str, value: float, t_ns: int) -> None:
    w.write(N.TRAIN_TOPIC.format(metric=metric), N.METRIC_TYPE,
            {"header": {"stamp": {"sec": int(t_ns // 1_000_000_000), "nanosec": int(t_ns % 1_000_000_000)},
                        "frame_id": ""},
             "name": [metric], "position": [float(value)], "velocity": [], "effort": []},
            log_time_ns=t_ns)


def _training_videos(paths) -> list[tuple[str, str, object]]:
    """(scene name, view, frames (T, H, W, 3) uint8) of every video and view of render-demos logs;
    the scene name is the log's file name and the demonstration's name, so that videos of
    different logs are different scenes."""
    from cbtools.ctrl.videos.logio import read_videos

    out = []
    for path in paths:
        for v in read_videos(path):
            for view, frames in sorted(v.frames.items()):
                out.append((f"{path.name}:{v.name}", view, frames))
    return out


@stage("train-ctrl", config=TrainCtrlConfig, version="1")
def train_ctrl_stage(ctx: StageContext, cfg: TrainCtrlConfig) -> dict:
    """The context translation model (`cbtools.ctrl.translation.model.CtrlNet`) trained with Adam
    on L_trans + L_rec + L_align (Eq 3.5-3.7, the reference code's scaling) over (source frame,
    context, target frame) triples of two different videos of one view. Writes a model log:
    the weights (attachment weights.pt), the architecture and {size, views, iterations,
    iterations_per_s, held-out scenes} (record cbtools.model), and per cfg.eval_every
    iterations /train/<metric> (loss, trans, rec, align: training running means; val_*:
    held-out scenes, eval mode) as sensor_msgs/JointState (name [metric], position [value]) at
    log time iteration x 1 ms."""
    from cbtools.ctrl.translation import model as M
    from cbtools.model_log import write_model

    if not ctx.inputs:
        raise BadInput("train-ctrl needs at least one render-demos log")
    videos = _training_videos(ctx.inputs)
    if not videos:
        raise BadInput(f"{ctx.inputs[0]}: topic '{N.VIDEO_INFO_TOPIC.format(demo='*')}': expected "
                       "render-demos videos, found none")
    sizes = {(f.shape[1], f.shape[2]) for _, _, f in videos}
    if len(sizes) > 1:
        raise BadInput(f"{ctx.inputs[0]}: videos of several frame sizes "
                       f"({', '.join(f'{h}x{w}' for h, w in sorted(sizes))}); expected one --size")
    h, w = sizes.pop()
    if h != w or h % 4:
        raise BadInput(f"{ctx.inputs[0]}: frames of {h}x{w} px; the model needs square frames whose "
                       "side is a multiple of 4")
    per_view: dict[str, int] = {}
    for _, view, _ in videos:
        per_view[view] = per_view.get(view, 0) + 1
    if max(per_view.values()) < 2:
        raise BadInput(f"{ctx.inputs[0]}: one video per view; train-ctrl pairs two different videos "
                       "of a view (render more with render-demos --scenes N)")
    seed = 0 if ctx.seed is None else ctx.seed
    out = M.train(videos, cfg, seed, ctx.progress)
    with ctx.writer() as wr:
        for row in out.history:
            t = row["iteration"] * ITERATION_NS
            for key in METRICS:
                if math.isfinite(row[key]):
                    _metric(wr, key, row[key], t)
        write_model(wr, N.MODEL_KIND, out.net.arch, out.net.state_dict(),
                    extra={"size": int(h), "views": list(out.views), "iterations": cfg.iterations,
                           "iterations_per_s": round(out.iterations_per_s, 3),
                           "held_out_scenes": list(out.held_out_scenes)})
    last = out.history[-1]
    figures = {"videos": len(videos), "views": ",".join(out.views), "iterations": cfg.iterations,
               "trans": round(last["trans"], 2), "rec": round(last["rec"], 2),
               "align": round(last["align"], 3), "iterations_per_s": round(out.iterations_per_s, 2)}
    if math.isfinite(last["val_trans"]):
        figures["val_trans"] = round(last["val_trans"], 2)
        figures["val_rec"] = round(last["val_rec"], 2)
    return figures


@stage("translate", config=TranslateConfig, version="1")
def translate_stage(ctx: StageContext, cfg: TranslateConfig) -> dict:
    """Every demonstration of VIDEOS translated into each scene of SCENES (their mean, Eq 3.9,
    and the first --singly one by one) on /translated/<scene>/<view>/<source>/image_raw;
    one TranslationResult per (scene, view, source) on /translation/result (the tile read back
    from the last translated frame; success: non-overlap <= --threshold-cm2) and Table 3.3
    (std_msgs/String on /translation/table, also printed). Log times: the translation clock
    of `cbtools.ctrl.translation.translate`."""
    from cbtools.ctrl.translation import translate as TR
    from cbtools.model_log import read_model

    if len(ctx.inputs) != 3:
        raise BadInput(f"translate takes a model log, a videos log and a scenes log, got "
                       f"{len(ctx.inputs)} inputs")
    model = read_model(ctx.inputs[0], N.MODEL_KIND, "translate")
    job = TR.load(model, ctx.inputs[1], ctx.inputs[2])  # every BadInput before any output
    with ctx.writer() as w:
        out = TR.translate(job, w, cfg, ctx.progress)
    print(out["table"])
    return out["figures"]
