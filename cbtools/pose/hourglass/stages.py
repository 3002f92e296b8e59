"""The train-2d and infer-2d stages (issue 12): thin adapters; heavy imports inside the functions."""

from __future__ import annotations

from cbtools.errors import BadInput
from cbtools.pose.hourglass.config import Infer2DConfig, Train2DConfig
from cbtools.stage import StageContext, stage


@stage("train-2d", config=Train2DConfig, version="1")
def train_2d_stage(ctx: StageContext, cfg: Train2DConfig) -> dict:
    """Stacked hourglass of §2.4.1 trained on the training split (``is_validation == false``)
    of annotated logs: 128-px (cpu) or 256-px (paper) crops of pad x the annotated machine box,
    a share ``whole_image`` of them of the whole image; Eq 2.1 heatmap loss on every stack,
    RMSprop. Writes a model log: the weights (attachment weights.pt), the preset, sizes and
    training-split normalisation (record cbtools.model), and per epoch /train/loss,
    /train/pck (training frames) and /train/val_loss, /train/val_pck (held-out frames,
    evaluation only) as sensor_msgs/JointState (name: the metric, position: its value) at
    log time epoch x 1 s."""
    from cbtools.model_log import write_model
    from cbtools.pose.hourglass import estimator
    from cbtools.pose.hourglass.data import read_frames

    if not ctx.inputs:
        raise BadInput("train-2d needs at least one annotated log")
    seed = 0 if ctx.seed is None else ctx.seed
    train, held_out = read_frames(ctx.inputs, cfg.pad, cfg.eval_frames, ctx.progress)
    out = estimator.train(train, held_out, cfg, seed, ctx.progress)
    with ctx.writer() as w:
        estimator.write_history(w, out.history)
        write_model(w, "pose2d", out.arch, out.net.state_dict(), out.extra)
    last = out.history[-1]
    return {"frames": len(train), "held_out": len(held_out), "epochs": cfg.epochs,
            "loss": round(last["loss"], 4), "pck": round(last["pck"], 1),
            "val_pck": round(last["val_pck"], 1), "images_per_s": round(out.images_per_s, 1)}


@stage("infer-2d", config=Infer2DConfig, version="1")
def infer_2d_stage(ctx: StageContext, cfg: Infer2DConfig) -> dict:
    """One /pose2d/keypoints (Keypoints2D) per image at the image's log time and stamp; x, y
    in px of the original image, score the heatmap peak (DARK decoding). The crop: where the
    image log has /pose/keypoints2d at the image's time, pad x its machine box (the MPII
    protocol of the seed's evaluation: the box is given at test time); where it has none (a
    raw recording) or with --crop two-pass, two passes: the whole image (the square box
    covering it), then pad x the machine box implied by the first pass's keypoints (their box
    scaled and shifted by the training split's median relation). is_validation and run are
    copied from the annotation where there is one."""
    from cbtools.model_log import read_model
    from cbtools.pose.hourglass import estimator

    if len(ctx.inputs) != 2:
        raise BadInput(f"infer-2d takes a model log and an image log, got {len(ctx.inputs)} inputs")
    model = read_model(ctx.inputs[0], "pose2d", "infer-2d")
    with ctx.writer() as w:
        return estimator.infer(model, ctx.inputs[1], w, cfg, ctx.progress)
