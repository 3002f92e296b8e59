"""Scale-out (issue 14): the same shards on local 1 process, local 2, Ray on 2 CPUs and a 2-node
local Ray cluster (1 CPU each), for the LfD protocol's GCO trials and a dataset collection.

    .venv/bin/python benchmarks/bench_scale.py                    # 150 GCO trials, 256 frames
    .venv/bin/python benchmarks/bench_scale.py --starts 4 --frames 32 --size 64   # a quick look

Each row: wall time, items/s and the ratio to local-1 in this run, the driver's peak RSS growth
while the shards ran (results are streamed back one shard at a time, so it stays flat), and
whether the results equal local-1's. Then a projection for N nodes from the measured per-shard
time and per-shard overhead. Run it on a quiet machine: every figure is wall-clock.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import threading
import time
from dataclasses import replace


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


class PeakRSS:
    """Peak growth of this process's resident memory while the block runs, MB."""

    def __enter__(self):
        self.base = self.peak = rss_mb()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._watch, daemon=True)
        self._t.start()
        return self

    def _watch(self):
        while not self._stop.wait(0.02):
            self.peak = max(self.peak, rss_mb())

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()
        self.growth = self.peak - self.base


# -- the two workloads ------------------------------------------------------------------------
def lfd_workload(starts: int):
    """Phase 1 only: 3 GCs x `starts` units, each a GCO, GCO1 and GC trial (IK + pybullet)."""
    from cbtools.lfd.demos import expert
    from cbtools.lfd.experiment import experiment as X

    demos = [d.poses for d in expert.collect_demos(seed=0)]
    cfg = X.ExperimentConfig(starts=starts, new_starts=0, new_targets=0, variants=False, refine=False)
    gcs = X.build_gcs(demos, cfg)
    work = X.units(gcs, cfg, seed=0)

    def run(processes: int):
        _, results = X.execute(work, gcs, replace(cfg, processes=processes))
        rows = sorted((str(r.method), int(r.trial), bool(r.success), str(r.failure_reason),
                       float(r.non_overlap_cm3), float(r.min_clearance_m)) for r in results)
        digest = hashlib.sha256(repr(rows).encode())     # exact floats: repr round-trips
        return len(results), digest.hexdigest()

    return run, len(work), "GCO trials"


def collect_workload(frames: int, size: int, triggers: int):
    """The rendering shards of collect-excavator: one camera run (`triggers` frames) per shard."""
    from cbtools.pose.collect.collect import plan_collection, render_runs
    from cbtools.sim.camera import Pinhole
    from cbtools.sim.excavator import CAMERA_MODES, make_rig

    rig = make_rig("excavator")
    cam = Pinhole(size, size, 50.0)
    plan = plan_collection(rig, cam, frames, triggers, CAMERA_MODES["excavator"], (), False, False, 0)

    def run(workers: int):
        h, n = hashlib.sha256(), 0
        for _run, shots in render_runs(plan, workers):       # consumed and dropped, as the writer does
            for rgb, depth, labels in shots:
                h.update(rgb.tobytes()), h.update(depth.tobytes()), h.update(labels.tobytes())
                n += 1
        return n, h.hexdigest()

    return run, frames, "frames"


# -- the four executors -------------------------------------------------------------------------
def measure(label, run, workers, executor, stage, address=""):
    from cbtools.pipeline import executors

    cfg = type("P", (), {"executor": executor, "ray_address": address})()
    with executors.placement(cfg, stage=stage, seed=0), PeakRSS() as mem:
        t0 = time.perf_counter()
        n, digest = run(workers)
        wall = time.perf_counter() - t0
    return {"label": label, "wall": wall, "n": n, "digest": digest, "rss": mem.growth, "executor": executor}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=50, help="units per GC: GCO trials = 3 x starts (150)")
    ap.add_argument("--frames", type=int, default=256, help="collection frames (256)")
    ap.add_argument("--size", type=int, default=256, help="image side, px (256)")
    ap.add_argument("--triggers", type=int, default=16, help="frames per run = per shard (16)")
    ap.add_argument("--only", choices=("lfd", "collect"), help="one workload only")
    ap.add_argument("--nodes", type=int, nargs="*", default=[1, 2, 4, 8, 16], help="projection: node counts")
    ap.add_argument("--cpus-per-node", type=int, default=2, help="projection: CPUs per node")
    args = ap.parse_args(argv)

    import ray
    from ray.cluster_utils import Cluster

    from cbtools.pipeline import executors

    loads = []
    if args.only != "collect":
        loads.append(("lfd-experiment", *lfd_workload(args.starts)))
    if args.only != "lfd":
        loads.append(("collect-excavator", *collect_workload(args.frames, args.size, args.triggers)))
    rows = {name: [] for name, *_ in loads}
    # local first: the collection's local pool forks, and a process running Ray must not fork
    for name, run, _items, _unit in loads:
        rows[name].append(measure("local, 1 process", run, 1, "local", name))
        rows[name].append(measure("local, 2 processes", run, 2, "local", name))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    for name, run, _items, _unit in loads:
        rows[name].append(measure("ray, 2 CPUs", run, 1, "ray", name))
        rows[name].append(measure("ray, 2 CPUs, warm again", run, 1, "ray", name))
    executors.shutdown()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    try:
        for name, run, _items, _unit in loads:
            rows[name].append(measure("ray, 2 nodes x 1 CPU", run, 1, "ray", name, cluster.address))
    finally:
        executors.shutdown()
        cluster.shutdown()

    cores = os.cpu_count()
    print(f"\nbench_scale: {cores} cores, load average {os.getloadavg()[0]:.1f} at the end "
          "(each run includes starting its workers)")
    for name, _run, items, unit in loads:
        base = rows[name][0]
        print(f"\n{name}: {items} {unit}, {base['n']} results; {_shards(name, items, 2, args)} shards on 2 CPUs")
        print(f"  {'executor':24s} {'wall s':>8s} {unit + '/s':>12s} {'x local-1':>10s} "
              f"{'driver RSS +MB':>15s}  same results")
        for r in rows[name]:
            print(f"  {r['label']:24s} {r['wall']:8.2f} {items / r['wall']:12.2f} {base['wall'] / r['wall']:10.2f} "
                  f"{r['rss']:15.1f}  {'yes' if r['digest'] == base['digest'] else 'NO'}")
        local2, ray2, warm = rows[name][1], rows[name][2], rows[name][3]
        print(f"  target ray-2 >= 0.9 x local-2: {local2['wall'] / ray2['wall']:.2f} x "
              f"({'met' if local2['wall'] / ray2['wall'] >= 0.9 else 'NOT met'})")
        _projection(name, items, unit, base["wall"], ray2["wall"], warm["wall"], args)


def _shards(name: str, items: int, cpus: int, args) -> int:
    """Shards of one run on `cpus` (lfd-experiment: 4 per CPU; collect: one per camera run)."""
    if name == "lfd-experiment":
        return min(items, 4 * cpus) if cpus > 1 else 1
    return -(-args.frames // args.triggers)


def _projection(name, items, unit, local1_s, cold_s, warm_s, args) -> None:
    """T(N) = start + (items x work per item + shards x overhead per shard) / min(CPUs, shards):
    the work per item from local-1; the overhead per shard from Ray on 2 CPUs with its workers
    already running (its CPU-seconds beyond local-1's: shipping shards and results, merging);
    the start (workers importing their modules) from the first Ray run less the warm one.
    Shards cap the CPUs one run can use."""
    per_item = local1_s / items
    overhead = max(0.0, warm_s * 2 - local1_s) / _shards(name, items, 2, args)
    start = max(0.0, cold_s - warm_s)
    c = args.cpus_per_node
    print(f"  model: {per_item:.3f} s per {unit[:-1]}, {overhead:.3f} s Ray overhead per shard, "
          f"{start:.1f} s to start the workers; projected with {c} CPUs a node ({unit}/s):")
    line = []
    for n in args.nodes:
        cpus = n * c
        shards = _shards(name, items, cpus, args)
        t = start + (items * per_item + shards * overhead) / min(cpus, shards)
        line.append(f"{n}: {items / t:.2f}")
    print("    nodes " + ", ".join(line))


if __name__ == "__main__":
    main()
