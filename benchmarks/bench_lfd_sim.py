"""Speed of the simulated LfD cell: collect 12 demonstrations, IK of a 1,500-waypoint
trajectory (target < 2 s), the same trajectory out of reach (target < 5 s, printed as a ratio
to the reachable one), and evaluate throughput (trials/s) on 1 and 2 processes.

    .venv/bin/python benchmarks/bench_lfd_sim.py [--trials 48] [--ik-only]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=48, help="trials per evaluate measurement")
    ap.add_argument("--ik-only", action="store_true", help="skip the evaluate measurements")
    args = ap.parse_args()

    import torch

    from cbtools.lfd.demos import expert
    from cbtools.lfd.execution import evaluate as E
    from cbtools.lfd.execution import ik
    from cbtools.sim import ceiling as C

    t = time.perf_counter()
    demos = expert.collect_demos(seed=0)
    print(f"collect-demos: 12 demonstrations ({sum(len(d.t_ns) for d in demos)} samples) "
          f"in {time.perf_counter() - t:.2f} s")

    torch.set_num_threads(1)
    solver = ik.IKSolver()
    d = demos[4]
    poses = C.tool_from_tile(d.poses[np.linspace(0, len(d.poses) - 1, 1500).round().astype(int)])
    solver.solve(poses[:50])                                          # warm-up
    times = []
    for _ in range(3):
        t = time.perf_counter()
        res = solver.solve(poses)
        times.append(time.perf_counter() - t)
    base = float(np.median(times))
    print(f"ik: 1500 waypoints in {base:.3f} s (median of 3, 1 thread; target < 2 s), "
          f"reachable {res.reachable.mean():.0%}, max error {1000 * res.pos_err.max():.3f} mm, "
          f"{solver.work / len(poses):.1f} DLS steps per waypoint")
    # the same path moved out of reach: 1.8 m (partly inside the reach bound: the stalled
    # polish) and 5 m (all beyond it: the reach bound alone)
    for dx in (1.8, 5.0):
        far = poses.copy()
        far[:, 0] += dx
        ts = []
        for _ in range(3):
            t = time.perf_counter()
            bad = solver.solve(far)
            ts.append(time.perf_counter() - t)
        print(f"ik: 1500 waypoints {dx:g} m out of reach in {np.median(ts):.3f} s "
              f"({np.median(ts) / base:.2f} x reachable; target < 5 s): {(~bad.reachable).sum()} "
              f"unreachable, {bad.out_of_reach.sum()} beyond the {solver.reach:.2f} m reach bound, "
              f"{solver.work / len(far):.1f} DLS steps per waypoint")
    if args.ik_only:
        return

    cell = C.site(d.target)
    trials = [E.Trial("gco", k, cell, res.q) for k in range(args.trials)]
    for procs in (1, 2):
        t = time.perf_counter()
        out = E.evaluate_trials(trials, E.EvalConfig(processes=procs))
        dt = time.perf_counter() - t
        print(f"evaluate: {len(out)} trials of 1500 waypoints on {procs} process(es): "
              f"{len(out) / dt:.2f} trials/s ({sum(r.success for r in out)} succeeded)")


if __name__ == "__main__":
    main()
