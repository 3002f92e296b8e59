"""The paper's ceiling-tile protocol (§3.6.1, Tables 3.4 and 3.5) end to end.

Phase 1: one GC per demonstrated target cell (3), `starts` start points drawn on each GC's
first cross-section (50), each reproduced with GC, GCO with one critical orientation (gco1)
and GCO with several (gco): 3 x 150 trials. Phase 2: `new_starts` start points (10) below
the grid and `new_targets` target cells never demonstrated (10), every pair reproduced by
Algorithm 3 from the translated GC of the nearest demonstrated cell with GC (gct) and GCO
(gcot) orientations: 2 x 100 trials. Where the adapted cylinder or the carried tile hits the
scene's boxes, Algorithm 4 asks the scripted expert for one demonstration of that scene from
that start (`refine`); such trials are counted separately.

Every trajectory is turned into joints by the batched IK and executed in pybullet by
`evaluate`; nothing is scored on the planned poses alone. Trials are independent shards.
The report (Tables 3.3-3.5) is `cbtools.lfd.experiment.tables`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cbtools.lfd.execution import evaluate as E
from cbtools.sim import ceiling as C

PHASE1 = ("gco", "gco1", "gc")
PHASE2 = ("gcot", "gct")
"""The seed's rows (Tables 3.4, 3.5), by its definitions: GC / GCT are positions only (the IK
leaves the orientation to the solver), GCOT is Algorithm 3 without refinement."""
EXTRA1 = ("gco1_min", "gc_level")
EXTRA2 = ("gcot_refined", "gct_level")
"""Labelled extra rows: GCO1 with Algorithm 2's literal global-minimum insertion point
(sensitivity of our band search), GC / GCT with the tile held level (slerp between level
orientations, full-pose IK: our earlier reading), and GCOT + Algorithm 4 refinement."""
POSITION_ONLY = ("gc", "gct")
"""Methods whose trajectories are executed from positions alone (ik position_only)."""


@dataclass(frozen=True)
class ExperimentConfig:
    """The protocol's sizes and the knobs of its stages."""

    starts: int = 50
    """Phase 1: start points per GC on its first cross-section."""
    new_starts: int = 10
    """Phase 2: start points outside the GCs."""
    new_targets: int = 10
    """Phase 2: never-demonstrated target cells (the first of ceiling.NEW_TARGETS)."""
    n: int = 1500
    """Waypoints per aligned demonstration."""
    epsilon: float = 0.002
    """RDP tolerance of the alignment, m."""
    refine: bool = True
    """Phase 2: also run the 'GCOT + refinement' row: on a collision of the adapted GC, one
    human-like demonstration (a nearby start, the demonstrator's noise) refines it (Algorithm 4).
    The GCOT row itself is always without refinement (the seed's protocol)."""
    variants: bool = True
    """Also run the labelled extra rows: GCO1 at the literal minimum-area insertion point and
    GC / GCT with the tile held level."""
    refine_start_m: float = 0.04
    """Std (m, per axis) of the refinement demonstration's start about the failed trial's start."""
    robot: str = "kr120"
    """Robot description."""
    threshold_cm3: float = 30.0
    """Success threshold on the non-overlap volume, cm^3."""
    processes: int = 1
    """Worker processes for IK + execution."""
    topic: str = "/demos/*/ee_pose"
    """Glob of the demonstration topics in the input log."""
    cell: str = "realistic"
    """Cell model: realistic (T-bar webs; robot links and gripper checked, arm_collision) or
    simple (flanges only, the tile alone checked)."""

    def __post_init__(self):
        from cbtools.lfd import checks as K
        from cbtools.sim.robots import urdf_path

        K.number("starts", self.starts, 0, K.MAX_STARTS, integer=True, why="MAX_STARTS")
        K.number("new_starts", self.new_starts, 0, K.MAX_STARTS, integer=True, why="MAX_STARTS")
        K.number("new_targets", self.new_targets, 0, len(C.NEW_TARGETS), integer=True,
                 why="the cells of ceiling.NEW_TARGETS")
        K.number("n", self.n, 2, K.MAX_POINTS, integer=True, why="MAX_POINTS")
        K.number("epsilon", self.epsilon, 0, 10, unit="m")
        for name in ("refine", "variants"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        K.number("refine_start_m", self.refine_start_m, 0, 1, unit="m")
        C.check_cell(self.cell)
        urdf_path(self.robot)
        K.number("threshold_cm3", self.threshold_cm3, 0, lo_open=True, unit="cm^3")
        K.number("processes", self.processes, 1, K.MAX_PROCESSES, integer=True, why="MAX_PROCESSES")
        if not isinstance(self.topic, str) or not self.topic:
            raise ValueError(f"topic must be a non-empty string, got {self.topic!r}")

    def methods(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(phase 1, phase 2) rows this configuration runs."""
        p1 = PHASE1 + (EXTRA1 if self.variants else ())
        p2 = PHASE2 + (("gcot_refined",) if self.refine else ()) + (("gct_level",) if self.variants else ())
        return p1, p2

    def trials(self, n_gcs: int) -> int:
        """Trials the protocol runs with ``n_gcs`` demonstrated cells."""
        p1, p2 = self.methods()
        return len(p1) * n_gcs * self.starts + len(p2) * self.new_starts * self.new_targets


@dataclass
class Plan:
    """One planned trial: a tile trajectory to execute in a scene."""

    method: str
    index: int
    cell: C.CellSpec
    trajectory: np.ndarray
    """(L, 7) tile poses, world."""
    start: np.ndarray
    refined: bool = False
    position_only: bool = False
    """Executed from the positions alone (the seed's GC): the IK leaves the orientation free."""
    same_as: str = ""
    """Not executed: its result is this method's trial of the same index (an unrefined
    'GCOT + refinement' trial is the GCOT trial)."""


@dataclass
class ExperimentResult:
    results: dict[str, list[E.TrialResult]] = field(default_factory=dict)
    plans: dict[str, list[Plan]] = field(default_factory=dict)

    def summary(self, method: str) -> dict:
        return E.summarize(self.results[method])


def target_cell_of(poses: np.ndarray) -> tuple[int, int]:
    """The grid cell a demonstration ends in (nearest cell centre to its last pose)."""
    last = np.asarray(poses)[-1]
    return int(np.rint(last[0] / C.MODULE)), int(np.rint(last[1] / C.MODULE))


def build_gcs(demos: list[np.ndarray], cfg: ExperimentConfig, names: list[str] | None = None) -> dict:
    """Group demonstrations by the cell they end in; one aligned GC per cell."""
    from cbtools.lfd.align.align import align_demos
    from cbtools.lfd.gc.gc import build_gc

    names = names or [f"demo {i}" for i in range(len(demos))]
    groups: dict[tuple[int, int], list[int]] = {}
    for i, d in enumerate(demos):
        groups.setdefault(target_cell_of(d), []).append(i)
    gcs = {}
    for cell, idx in sorted(groups.items()):
        al = align_demos([demos[i] for i in idx], epsilon=cfg.epsilon, n=cfg.n, names=[names[i] for i in idx])
        gcs[cell] = build_gc(al.aligned)
    return gcs


def phase2_starts(k: int, rng: np.random.Generator) -> np.ndarray:
    """k start positions of the tile below the grid, away from every GC's start: (k, 3)."""
    lo, hi = np.array([0.95, -0.9, C.GRID_Z - 0.62]), np.array([1.75, 0.9, C.GRID_Z - 0.48])
    return lo + rng.random((k, 3)) * (hi - lo)


@dataclass(frozen=True)
class Unit:
    """One independent shard of the protocol: one start in one scene, every method of its phase."""

    phase: int
    target: tuple[int, int]
    gc_cell: tuple[int, int]
    """The demonstrated cell whose GC is used (translated in phase 2)."""
    start: np.ndarray
    first_index: int
    """Trial index of this unit within each of its methods."""
    seed: tuple[int, ...]


def units(gcs: dict, cfg: ExperimentConfig, seed: int) -> list[Unit]:
    """Every unit of the protocol, seeded independently (same results on any number of workers)."""
    from cbtools.lfd.reproduce.reproduce import sample_section_point

    rng = np.random.default_rng([seed, 0])
    out = []
    for cell_idx, gc in gcs.items():
        for _ in range(cfg.starts):
            p0 = sample_section_point(gc, 0, rng)
            out.append(Unit(1, cell_idx, cell_idx, p0, sum(u.phase == 1 for u in out), (seed, 1, len(out))))
    starts = phase2_starts(cfg.new_starts, rng)
    demo_cells = np.array(sorted(gcs))
    for target in C.NEW_TARGETS[: cfg.new_targets]:
        near = tuple(int(v) for v in demo_cells[np.argmin(np.linalg.norm(demo_cells - np.array(target), axis=1))])
        for p0 in starts:
            k = sum(u.phase == 2 for u in out)
            out.append(Unit(2, tuple(target), near, p0, k, (seed, 2, k)))
    return out


def plan_unit(unit: Unit, gc, cfg: ExperimentConfig) -> list[Plan]:
    """The trajectories of one unit: GC / GCO1 / GCO (+ extra rows) in phase 1; GCT / GCOT by
    Algorithm 3 (+ GCOT refined by Algorithm 4 on a collision, + GCT level) in phase 2."""
    from dataclasses import replace

    from cbtools.lfd.demos.expert import refinement_demo
    from cbtools.lfd.reproduce.refine import boxes_array, check_collision, landing_for, refine
    from cbtools.lfd.reproduce.reproduce import reproduce, reproduce_detail

    rng = np.random.default_rng(list(unit.seed))
    cell = C.site(unit.target, cfg.cell)
    p1, p2 = cfg.methods()
    i, p0 = unit.first_index, unit.start
    if unit.phase == 1:
        plans = [Plan(m, i, cell, reproduce(gc, p0, None, m, rng=rng), p0, position_only=m in POSITION_ONLY)
                 for m in PHASE1]
        if "gco1_min" in p1:
            literal = replace(gc, insertion_index=int(np.argmin(gc.areas)))
            plans.append(Plan("gco1_min", i, cell, reproduce(literal, p0, None, "gco1", rng=rng), p0))
        if "gc_level" in p1:
            plans.append(Plan("gc_level", i, cell, plans[2].trajectory, p0))
        return plans
    plans, reps = [], {}
    for m in PHASE2:
        reps[m] = reproduce_detail(gc, p0, cell.target_center(), m[:-1], rng=rng)
        plans.append(Plan(m, i, cell, reps[m].trajectory, p0, position_only=m in POSITION_ONLY))
    if "gcot_refined" in p2:
        rep = reps["gcot"]
        # the landing zone of evaluate (ceiling.in_landing_zone): above the webs when there are
        landing = landing_for(cell)
        if check_collision(rep.gc, boxes_array(cell.boxes()), rep.trajectory, landing=landing).collides:
            # Algorithm 4's human: a demonstration of this scene from a start near the failed
            # one (not the test start), with the demonstrator's own noise
            new_demo = refinement_demo(cell, p0, rep.gc.n, cfg.refine_start_m, rng)
            if new_demo is None:
                raise ValueError(f"cell {cell.target}: no refinement demonstration near the start "
                                 f"{p0.round(3).tolist()}")
            traj = refine(rep.gc, boxes_array(cell.boxes()), new_demo, rep.trajectory, method="gco",
                          epsilon=cfg.epsilon, landing=landing).trajectory
            plans.append(Plan("gcot_refined", i, cell, traj, p0, refined=True))
        else:
            plans.append(Plan("gcot_refined", i, cell, rep.trajectory, p0, same_as="gcot"))
    if "gct_level" in p2:
        plans.append(Plan("gct_level", i, cell, reps["gct"].trajectory, p0))
    return plans


def _execute(args) -> tuple[list[Plan], list[E.TrialResult]]:
    """Plan, IK (batched over the shard's trajectories) and execute one shard of units."""
    shard, gcs, cfg = args
    import torch

    from cbtools.lfd.execution.ik import IKConfig, IKSolver

    torch.set_num_threads(1)
    from dataclasses import replace

    plans = [p for u in shard for p in plan_unit(u, gcs[u.gc_cell], cfg)]
    solver = IKSolver(IKConfig(robot=cfg.robot))
    # batches of equal-length trajectories: a row's answer never depends on its batch-mates,
    # so the results are the same on any number of workers
    by_len: dict[tuple[int, bool], list[int]] = {}
    for i, p in enumerate(plans):
        if not p.same_as:
            by_len.setdefault((len(p.trajectory), p.position_only), []).append(i)
    solved: dict[int, object] = {}
    for (_, pos_only), idx in by_len.items():
        for k in range(0, len(idx), 24):
            chunk = idx[k:k + 24]
            batch = np.stack([plans[i].trajectory for i in chunk])
            res = (solver.solve(batch, position_only=True, tcp_z=C.GRIPPER_OFFSET) if pos_only
                   else solver.solve(C.tool_from_tile(batch)))
            for i, r in zip(chunk, res):
                solved[i] = r
    run = [i for i, p in enumerate(plans) if not p.same_as]
    trials = [E.Trial(plans[i].method, plans[i].index, plans[i].cell, solved[i].q, solved[i].reachable,
                      plans[i].start, plans[i].refined) for i in run]
    done = dict(zip(run, E.evaluate_trials(trials, E.EvalConfig(robot=cfg.robot, threshold_cm3=cfg.threshold_cm3,
                                                                 arm=C.ARM_CHECK[cfg.cell]))))
    by_key = {(plans[i].method, plans[i].index, tuple(plans[i].start)): r for i, r in done.items()}
    results = [done[i] if i in done else replace(by_key[(p.same_as, p.index, tuple(p.start))], method=p.method)
               for i, p in enumerate(plans)]
    return plans, results


SERIAL_SHARDS = 4
"""Shards of the work in one process (progress steps; see `execute`)."""


def execute(work: list[Unit], gcs: dict, cfg: ExperimentConfig, progress=None):
    """Run the units as shards on the stage's executor (cbtools.pipeline.executors: `cfg.processes`
    local processes unless it runs on Ray); (plans, results), shard by shard in shard order."""
    from cbtools.pipeline import executors

    ex = executors.current(cfg.processes)
    # one process still takes a few shards, so its progress moves (each costs one world
    # and solver set-up, about a second); the results do not depend on the sharding
    n_shards = max(1, min(len(work), ex.parallelism * 4 if ex.parallelism > 1 else SERIAL_SHARDS))
    shards = [work[k::n_shards] for k in range(n_shards)]
    plans, results = [], []
    for p, r in ex.map(_execute, shards, shared=(gcs, cfg), passthrough=(E.TrialTooLong,),
                       sizes=[len(s) for s in shards], unit="start"):
        plans += p
        results += r
        if progress:
            progress(len(r))
    return plans, results


def run_experiment(demos: list[np.ndarray], cfg: ExperimentConfig, seed: int = 0,
                   names: list[str] | None = None, progress=None) -> ExperimentResult:
    """The whole protocol on raw demonstrations (each (N, 7) tile poses, world).

    ValueError before any work when it would run more than MAX_TRIALS trials."""
    from cbtools.lfd.checks import MAX_TRIALS

    cells = {target_cell_of(d) for d in demos}
    if cfg.trials(len(cells)) > MAX_TRIALS:
        p1, p2 = cfg.methods()
        raise ValueError(f"{len(cells)} demonstrated cell(s) x {cfg.starts} starts x {len(p1)} methods + "
                         f"{cfg.new_starts} new starts x {cfg.new_targets} new targets x {len(p2)} methods = "
                         f"{cfg.trials(len(cells))} trials; at most MAX_TRIALS = {MAX_TRIALS}")
    gcs = build_gcs(demos, cfg, names)
    plans, results = execute(units(gcs, cfg, seed), gcs, cfg, progress)
    out = ExperimentResult()
    p1, p2 = cfg.methods()
    for m in p1 + p2:
        order = sorted((i for i, p in enumerate(plans) if p.method == m), key=lambda i: plans[i].index)
        out.plans[m] = [plans[i] for i in order]
        out.results[m] = [results[i] for i in order]
    return out
