"""Speed of the LfD core on the paper's scale: 12 demonstrations of 2,000-6,000 raw points.

    .venv/bin/python benchmarks/bench_lfd_algo.py [--repeat 3]

Prints wall times (best of --repeat): align of all 12 (target < 1 s), gc of the 12 aligned
demos (target < 0.5 s), 150 GCO reproductions (3 GCs x 50 starts on the first cross-section,
target < 2 s), plus the `rdp` package's iterative mode on one demo for comparison, and the
align / gc / reproduce stages end to end on MCAP files.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def best(fn, repeat: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    from cbtools.lfd.align.align import align_demos, rdp_mask
    from cbtools.lfd.demos.expert import collect_demos
    from cbtools.lfd.gc.gc import build_gc
    from cbtools.lfd.reproduce.reproduce import reproduce, sample_section_point

    demos = collect_demos(seed=0)
    raw = [d.poses for d in demos]
    print(f"demos: {len(raw)}, raw points {min(map(len, raw))}-{max(map(len, raw))} "
          f"(total {sum(map(len, raw))})")

    t, res = best(lambda: align_demos(raw, epsilon=0.002, n=1500), args.repeat)
    print(f"align (RDP + resample + DTW), 12 demos -> 1500:  {t:.3f} s   (target < 1 s)")
    t, _gc12 = best(lambda: build_gc(res.aligned), args.repeat)
    print(f"gc, 12 aligned demos x 1500:                    {t:.3f} s   (target < 0.5 s)")

    cells = [align_demos([d.poses for d in demos if d.target == target], epsilon=0.002, n=1500).aligned
             for target in sorted({d.target for d in demos})]
    t, gcs = best(lambda: [build_gc(a) for a in cells], args.repeat)
    print(f"gc, 3 cells x 4 aligned demos (the paper's 3 GCs): {t:.3f} s")
    rng = np.random.default_rng(0)
    starts = [(g, sample_section_point(g, 0, rng)) for g in gcs for _ in range(50)]
    t, _ = best(lambda: [reproduce(g, p, method="gco") for g, p in starts], args.repeat)
    print(f"reproduce gco, 150 trials (3 GCs x 50 starts):  {t:.3f} s   (target < 2 s)")
    far = [(g, g.directrix[0] + [0.15, 0.1, -0.2]) for g in gcs]
    t, _ = best(lambda: [reproduce(g, p, g.directrix[-1] + [0.6, 0, 0], method="gco") for g, p in far],
                args.repeat)
    print(f"reproduce with Algorithm 3 case 3 (GC rebuilt): {t / len(far) * 1e3:.1f} ms per trial")

    import rdp

    one = raw[int(np.argmax([len(r) for r in raw]))][:, :3]
    t_mine, _ = best(lambda: rdp_mask(one, 0.002), args.repeat)
    t0 = time.perf_counter()
    rdp.rdp(one, 0.002, algo="iter", return_mask=True)
    t_pkg = time.perf_counter() - t0
    print(f"RDP on {len(one)} points: cbtools {t_mine * 1e3:.1f} ms, rdp package iter {t_pkg * 1e3:.0f} ms")

    import cbtools.lfd.align.stages
    import cbtools.lfd.gc.stages
    import cbtools.lfd.reproduce.stages  # noqa: F401
    from cbtools.lfd.gc.logio import POSE_TYPE, pose_msg
    from cbtools.log import LogWriter
    from cbtools.stage import run_stage

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        with LogWriter(d / "demos.mcap") as w:
            for dm in demos:
                for tt, row in zip(dm.t_ns, dm.poses):
                    w.write(f"/demos/{dm.name}/ee_pose", POSE_TYPE, pose_msg(row, "world", int(tt)),
                            log_time_ns=int(tt))
        for name, inp, out, params in [("align", "demos", "aligned", {}), ("gc", "aligned", "gc", {}),
                                       ("reproduce", "gc", "traj", {"method": "gco"})]:
            t0 = time.perf_counter()
            run_stage(name, [d / f"{inp}.mcap"], d / f"{out}.mcap", params, seed=0)
            print(f"stage {name:9s} end to end (MCAP in/out):      {time.perf_counter() - t0:.3f} s")


if __name__ == "__main__":
    main()
