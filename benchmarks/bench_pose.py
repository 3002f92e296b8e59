"""Speed of the pose estimators (issue 12): training images/s and inference frames/s of the 2D
net at both presets, the lifting net, the IMU pose, and EKF / DNN fusion per frame.

    .venv/bin/python benchmarks/bench_pose.py [--frames 96] [--paper-frames 16]

Everything runs in this one process on one freshly collected lab log (kuka-bucket, 256 px),
through the stages themselves (`cbtools.stage.run_stage`), so the figures are what a user's
command gets; each stage reports its own rate (it times its work, not the log reading).
Ratios are against the cpu preset measured in the same run. Run it on a quiet machine: the
two cores are shared, and a busy machine lowers every figure.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=96, help="lab frames collected (cpu preset)")
    ap.add_argument("--paper-frames", type=int, default=16,
                    help="frames the paper preset trains and infers on (it is ~30x slower on CPU)")
    ap.add_argument("--epochs", type=int, default=1)
    args = ap.parse_args()

    from cbtools.stage import run_stage

    rows = []
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)

        def stage(name, inputs, out, params, seed=None):
            t0 = time.perf_counter()
            figures = run_stage(name, inputs, d / out, params, seed=seed)
            return figures, time.perf_counter() - t0

        stage("collect-excavator", [], "lab.mcap", {"machine": "kuka-bucket", "frames": args.frames,
                                                    "size": 256, "randomize": True,
                                                    "image_format": "jpeg"}, seed=0)
        stage("annotate", [d / "lab.mcap"], "ann.mcap", {"val_fraction": 0.25}, seed=0)
        stage("collect-excavator", [], "small.mcap", {"machine": "kuka-bucket",
                                                      "frames": args.paper_frames, "size": 256,
                                                      "triggers": args.paper_frames,
                                                      "image_format": "jpeg"}, seed=1)
        stage("annotate", [d / "small.mcap"], "small_ann.mcap", {"val_fraction": 0.0}, seed=1)

        f, _ = stage("train-2d", [d / "ann.mcap"], "m_cpu.mcap",
                     {"preset": "cpu", "epochs": args.epochs, "eval_frames": 0}, seed=0)
        train_cpu = f["images_per_s"]
        f, _ = stage("train-2d", [d / "small_ann.mcap"], "m_paper.mcap",
                     {"preset": "paper", "epochs": 1, "eval_frames": 0}, seed=0)
        train_paper = f["images_per_s"]
        rows.append(("train-2d, training images/s", train_cpu, train_paper))
        f, _ = stage("infer-2d", [d / "m_cpu.mcap", d / "ann.mcap"], "e_cpu.mcap", {})
        infer_cpu = f["frames_per_s"]
        f, _ = stage("infer-2d", [d / "m_paper.mcap", d / "small_ann.mcap"], "e_paper.mcap", {})
        infer_paper = f["frames_per_s"]
        rows.append(("infer-2d, frames/s", infer_cpu, infer_paper))
        f_raw, _t_raw = stage("infer-2d", [d / "m_cpu.mcap", d / "ann.mcap"], "e_raw.mcap",
                             {"crop": "two-pass"})
        rows.append(("infer-2d two-pass (raw recording), frames/s", f_raw["frames_per_s"], None))

        f, t = stage("train-3d", [d / "ann.mcap", d / "e_cpu.mcap"], "m3.mcap", {"epochs": 20}, seed=0)
        rows.append(("train-3d, s per epoch", f["s_per_epoch"], None))
        f, _ = stage("infer-3d", [d / "m3.mcap", d / "e_cpu.mcap", d / "ann.mcap"], "e3.mcap", {})
        rows.append(("infer-3d, ms per frame", f["ms_per_frame"], None))
        f, t = stage("imu-pose", [d / "ann.mcap"], "imu.mcap", {})
        rows.append(("imu-pose, ms per frame (stage wall)", 1000 * t / f["frames"], None))
        f, _ = stage("train-fusion", [d / "ann.mcap", d / "imu.mcap", d / "e_cpu.mcap"], "mf.mcap",
                     {"epochs": 20}, seed=0)
        f, _ = stage("fuse", [d / "ann.mcap", d / "e3.mcap", d / "imu.mcap"], "ekf.mcap",
                     {"method": "ekf"})
        ekf = f["ms_per_frame"]
        f, _ = stage("fuse", [d / "mf.mcap", d / "ann.mcap", d / "e_cpu.mcap", d / "imu.mcap"],
                     "dnn.mcap", {"method": "dnn"})
        rows.append(("fuse, ms per frame (EKF | DNN)", ekf, f["ms_per_frame"]))

    print(f"pose estimators, one process, {args.frames} lab frames at 256 px "
          f"(paper preset: {args.paper_frames})")
    print(f"{'figure':48s} {'cpu preset':>12s} {'paper preset':>13s} {'paper / cpu':>12s}")
    for name, a, b in rows:
        ratio = f"{b / a:12.3f}" if b is not None and a else " " * 12
        bs = f"{b:13.2f}" if b is not None else " " * 13
        print(f"{name:48s} {a:12.2f} {bs} {ratio}")
    print("(fuse: the second column is DNN, not the paper preset; ratio = DNN / EKF)")


if __name__ == "__main__":
    main()
