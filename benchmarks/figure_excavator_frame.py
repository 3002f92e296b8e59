"""Make docs/excavator_frame.png: site-rig frames with their annotation drawn (README figure).

    .venv/bin/python benchmarks/figure_excavator_frame.py [-o docs/excavator_frame.png]

Keypoints are coloured by visibility (green visible, red occluded), bones white, the
machine's bounding box blue. Frames come from `collect-excavator --randomize` + `annotate`.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--output", type=Path, default=Path("docs/excavator_frame.png"))
    ap.add_argument("--seed", type=int, default=4)
    args = ap.parse_args()
    from PIL import Image

    from cbtools.log import LogReader
    from cbtools.pose import constants as C
    from cbtools.pose.draw import draw_annotation
    from cbtools.pose.messages import decode_image
    from cbtools.stage import run_stage

    with tempfile.TemporaryDirectory() as tmp:
        raw, ann = Path(tmp) / "c.mcap", Path(tmp) / "a.mcap"
        run_stage("collect-excavator", [], raw, dict(machine="excavator", frames=4, triggers=1,
                                                     size=256, randomize=True), seed=args.seed)
        run_stage("annotate", [raw], ann, {}, seed=0)
        with LogReader(ann) as r:
            imgs = {m.log_time_ns: decode_image(m.msg) for m in r.messages(C.TOPIC_IMAGE)}
            tiles = [draw_annotation(imgs[m.log_time_ns], m.msg.x, m.msg.y,
                                     np.frombuffer(bytes(m.msg.visibility), np.uint8), m.msg.bbox, scale=2)
                     for m in r.messages(C.TOPIC_KEYPOINTS_2D)]
    grid = np.concatenate([np.concatenate(tiles[:2], axis=1), np.concatenate(tiles[2:4], axis=1)], axis=0)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(grid).save(args.output, optimize=True)
    print(f"wrote {args.output} ({args.output.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
