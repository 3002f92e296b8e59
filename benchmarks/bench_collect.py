"""Speed of collect-excavator (frames/s at 256 and 512 px on 1 and 2 processes) and annotate.

    .venv/bin/python benchmarks/bench_collect.py [--frames 128] [--machine excavator]

Target (issue 5): >= 40 frames/s at 256 px on two cores. Collection shards by camera pose
(one run = one shard), so --workers N renders N runs at once; the parent process samples the
IMU/encoder streams and writes the log. Figures are wall-clock, end to end (plan, IMU
simulation, rendering, CDR encoding, zstd-compressed MCAP writing).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=128)
    ap.add_argument("--machine", default="excavator")
    ap.add_argument("--sizes", default="256,512")
    ap.add_argument("--image-format", default="raw")
    args = ap.parse_args()
    from cbtools.stage import run_stage

    print(f"cores: {os.cpu_count()}, machine: {args.machine}, frames: {args.frames}, "
          f"image format: {args.image_format}")
    print(f"{'stage':<18}{'size':>6}{'procs':>7}{'frames/s':>10}{'seconds':>9}{'MB':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for size in (int(s) for s in args.sizes.split(",")):
            for workers in (1, 2):
                out = Path(tmp) / f"c{size}_{workers}.mcap"
                t = time.perf_counter()
                run_stage("collect-excavator", [], out, dict(
                    machine=args.machine, frames=args.frames, size=size, workers=workers,
                    image_format=args.image_format), seed=0)
                dt = time.perf_counter() - t
                print(f"{'collect-excavator':<18}{size:>6}{workers:>7}{args.frames / dt:>10.1f}"
                      f"{dt:>9.2f}{out.stat().st_size / 1e6:>8.1f}")
            src = Path(tmp) / f"c{size}_1.mcap"
            t = time.perf_counter()
            run_stage("annotate", [src], Path(tmp) / f"a{size}.mcap", {"passthrough": False}, seed=0)
            dt = time.perf_counter() - t
            print(f"{'annotate':<18}{size:>6}{1:>7}{args.frames / dt:>10.1f}{dt:>9.2f}")


if __name__ == "__main__":
    main()
