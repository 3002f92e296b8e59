"""Figures 2.21, 2.22 and 2.25 of the seed from a score-pose result (headless, matplotlib Agg).

    cbtools score-pose PROTOCOL.mcap imu.mcap est3d.mcap ekf.mcap dnn.mcap --json > score.json
    python scripts/pose_figures.py score.json -o docs/figures
    python scripts/pose_figures.py errors.mcap -o docs/figures      # a score-pose -o log

Writes, from the result's ``protocol`` section (the §2.6.3 occlusion protocol):

* ``fig_2_21_bucket_vision_imu.png``: bucket X, Y, Z error per protocol point, vision vs IMU
  (the seed's Fig 2.21 compares the two against the truth; here errors are drawn directly);
* ``fig_2_22_cumulative.png``: cumulative bucket error per axis over the points, one panel per
  method (the seed draws it for vision only);
* ``fig_2_25_fusion.png``: bucket X, Y, Z error per point for every method (vision, IMU,
  EKF, DNN, ...) and their mean per axis;
* with ``--curves MODEL.mcap...``, ``learning_curves.png``: the models' ``/train/*`` series.

The protocol's phases are shaded: IMU missing (4-6), bucket covered (10-12), both (13-16).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

STYLE = {"vision": {"marker": "*", "ls": "--"}, "imu": {"marker": "o", "ls": ":"},
         "ekf": {"marker": "x", "ls": "-"}, "dnn": {"marker": "s", "ls": "-"}}
NAME = {"vision": "3D vision", "imu": "sensor (IMU)", "ekf": "EKF fusion", "dnn": "DNN fusion"}
AXES = "xyz"


def load(path: Path) -> dict:
    if path.suffix == ".mcap":
        from cbtools.pose.scoring.logio import read_result

        return read_result(path)
    return json.loads(path.read_text())


def _phases(ax, n: int) -> None:
    from cbtools.pose.occlude.occlude import protocol

    imu, img = protocol(n)
    for mask, colour, label in ((imu & ~img, "tab:orange", "IMU missing"),
                                (img & ~imu, "tab:blue", "bucket covered"),
                                (imu & img, "tab:red", "both")):
        for i, on in enumerate(mask):
            if on:
                ax.axvspan(i + 0.5, i + 1.5, color=colour, alpha=0.08, lw=0,
                           label=label if i == int(mask.argmax()) else None)


def _label(m: str) -> str:
    return NAME.get(m.split("-", maxsplit=1)[0], m)


def _per_point(methods: dict, points: list[int], title: str, path: Path) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharex=True)
    for ax, a in zip(axes, AXES):
        _phases(ax, len(points))
        for m, r in methods.items():
            y = [float("nan") if v is None else v for v in r[a]]
            ax.plot(points, y, label=_label(m), **STYLE.get(m.split("-")[0], {"marker": "."}))
        ax.set_title(f"bucket {a.upper()} error")
        ax.set_xlabel("protocol point")
        ax.set_ylabel("mm")
        ax.set_xticks(points)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figures(result: dict, out: Path, prefix: str = "") -> list[Path]:
    proto = result.get("protocol")
    if not proto:
        raise SystemExit("the score-pose result has no protocol section (score an occlusion-"
                         "protocol log: collect-excavator --repeat-task, occlude, annotate)")
    out.mkdir(parents=True, exist_ok=True)
    points = proto["points"]
    rank = {m: i for i, m in enumerate(STYLE)}
    methods = dict(sorted(proto["methods"].items(), key=lambda kv: (rank.get(kv[0].split("-")[0], 9), kv[0])))
    reps = proto["repeats"]
    written = []
    pair = {m: r for m, r in methods.items() if m.split("-")[0] in ("vision", "imu")}
    if pair:
        p = out / f"{prefix}fig_2_21_bucket_vision_imu.png"
        _per_point(pair, points, f"Fig 2.21: bucket error, vision vs sensor ({reps} repeats)", p)
        written.append(p)

    fig, axes = plt.subplots(1, len(methods), figsize=(4 * len(methods), 3.6), squeeze=False)
    for ax, (m, r) in zip(axes[0], methods.items()):
        for a, style in zip(AXES, ("-", "x-", "o-")):
            ax.plot(points, r["cumulative"][a], style, label=a.upper())
        ax.set_title(f"{_label(m)}: cumulative error")
        ax.set_xticks(points)
        ax.set_xlabel("protocol point")
        ax.set_ylabel("mm")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    p = out / f"{prefix}fig_2_22_cumulative.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    written.append(p)

    p = out / f"{prefix}fig_2_25_fusion.png"
    _per_point(methods, points, "Fig 2.25: bucket error by method; mean of X/Y/Z over the points: "
               + ", ".join(f"{_label(m)} {r['mean']['xyz']:.1f} mm" for m, r in methods.items()
                           if r["mean"]["xyz"] is not None), p)
    written.append(p)
    return written


def curves(models: list[Path], out: Path, prefix: str = "") -> Path:
    """``learning_curves.png``: every ``/train/*`` series (one JointState per epoch, position[0]
    the value) of the given model logs (train-2d, train-3d, train-fusion), one panel per model;
    the held-out (``val_``) series are evaluation only."""
    from cbtools.log import LogReader

    fig, axes = plt.subplots(1, len(models), figsize=(4.5 * len(models), 3.6), squeeze=False)
    for ax, path in zip(axes[0], models):
        with LogReader(path) as r:
            stage = (r.provenance() or {}).get("stage", path.stem)
            twin = None
            for topic in r.topics():
                if not topic.startswith("/train/") or topic.endswith("/lr"):
                    continue
                pts = [(m.log_time_ns / 1e9, float(m.msg.position[0])) for m in r.messages(topic)]
                name = topic[len("/train/"):]
                if "pck" in name and twin is None:
                    twin = ax.twinx()
                    twin.set_ylabel("PCKb@0.5 (%)")
                target = twin if "pck" in name else ax
                target.plot(*zip(*pts), ("--" if name.startswith("val") else "-") + ("o" if "pck" in name else ""),
                            label=name, markersize=3, color="tab:green" if "pck" in name else None)
            if twin is not None:
                twin.legend(fontsize=7, loc="center right")
            ax.set_ylabel("loss")
        ax.set_title(f"{path.stem} ({stage})")
        ax.set_xlabel("epoch")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    p = out / f"{prefix}learning_curves.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return p


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("result", type=Path, help="score-pose --json output, or a score-pose -o log")
    ap.add_argument("-o", "--out", type=Path, required=True, help="folder for the PNGs")
    ap.add_argument("--prefix", default="", help="file name prefix (e.g. lab_)")
    ap.add_argument("--curves", type=Path, nargs="*", default=[],
                    help="model logs (train-2d/3d/fusion) whose /train/* curves to draw")
    args = ap.parse_args(argv)
    for p in figures(load(args.result), args.out, args.prefix):
        print(p)
    if args.curves:
        print(curves(args.curves, args.out, args.prefix))
    return 0


if __name__ == "__main__":
    sys.exit(main())
