"""Figures of the CTRL pipeline (issue 13): learning curves and a strip of frames.

    .venv/bin/python scripts/ctrl_figures.py runs/ctrl [--out docs]

Reads runs/ctrl/{ctrl,policy,policy_oracle,videos... }.mcap as `cbtools run
pipelines/ceiling_tile_ctrl.toml --out runs/ctrl` leaves them and writes
* ctrl_learning_curves.png: train-ctrl's L_trans / L_rec / L_align on training pairs and on
  held-out scenes' pairs, and train-policy's mean episode return and final distance to the
  rest pose per TRPO update, translated reward beside the oracle reward;
* ctrl_frames.png: for the first phase-1 and phase-2 scenes, a demonstration (source), the
  scene's first frame (context), the mean translated frames and what the policy's camera saw.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def curve(path: Path, metric: str) -> tuple[np.ndarray, np.ndarray]:
    from cbtools.log import LogReader, read_frame

    topic = f"/train/{metric}"
    with LogReader(path) as r:
        if topic not in r.topics():
            return np.zeros(0), np.zeros(0)
    df = read_frame(path, topic)
    return df["log_time"].to_numpy(), np.array([p[0] for p in df["position"].to_list()])


def learning_curves(run: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 4, figsize=(17, 3.8))
    for k, (name, title) in enumerate((("trans", "L_trans (Eq 3.5)"), ("rec", "L_rec (Eq 3.6)"),
                                       ("align", "L_align (Eq 3.7)"))):
        for prefix, style, label in (("", "-", "training pairs"), ("val_", "--", "held-out scenes")):
            t, v = curve(run / "ctrl.mcap", prefix + name)
            if len(t):
                ax[k].plot(t / 1e6, v, style, label=label)   # log time = iteration x 1 ms
        ax[k].set(title=f"train-ctrl: {title}", xlabel="iteration", yscale="log")
        ax[k].legend()
    for log, label in (("policy.mcap", "translated reward (Eq 3.10)"), ("policy_oracle.mcap", "oracle reward")):
        if not (run / log).exists():
            continue
        _, steps = curve(run / log, "timesteps")
        _, ret = curve(run / log, "mean_return")
        _, dist = curve(run / log, "final_distance_m")
        ax[3].plot(steps, dist, label=f"{label}: final distance, m")
        ax3 = ax[3]
        ax3.plot(steps, -ret, ":", label=f"{label}: -(mean return)")
    ax[3].set(title="train-policy (TRPO)", xlabel="environment steps", yscale="log")
    ax[3].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "ctrl_learning_curves.png", dpi=110)
    print(out / "ctrl_learning_curves.png")


def frames(run: Path, out: Path) -> None:
    from PIL import Image

    from cbtools.ctrl.videos.logio import read_scenes, read_videos
    from cbtools.log import LogReader
    from cbtools.pose.messages import decode_image

    demo = read_videos(run / "demo_videos.mcap")[0].frames["iso"]
    rows = []
    for phase in (1, 2):
        scene, images = read_scenes(run / f"scenes{phase}.mcap")[0]
        row = [demo[j] for j in range(0, len(demo), 4)] + [images["iso"]]
        for log, topic in ((f"translated{phase}.mcap", f"/translated/{scene.name}/iso/mean/image_raw"),
                           (f"trials{phase}.mcap", f"/executed/{scene.name}/iso/image_raw")):
            with LogReader(run / log) as r:
                got = [decode_image(m.msg) for m in r.messages(topic)] if topic in r.topics() else []
            row += got[::4]
        rows.append(np.concatenate(row, axis=1))
    width = max(r.shape[1] for r in rows)
    img = np.concatenate([np.pad(r, ((0, 2), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows])
    Image.fromarray(img).resize((img.shape[1] * 3, img.shape[0] * 3), Image.NEAREST).save(out / "ctrl_frames.png")
    print(out / "ctrl_frames.png")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs"))
    args = ap.parse_args()
    learning_curves(args.run, args.out)
    frames(args.run, args.out)


if __name__ == "__main__":
    main()
