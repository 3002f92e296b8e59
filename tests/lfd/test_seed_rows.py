"""Tables 3.4 / 3.5 by the seed's definitions (issue 11): the rows, their statistics on
hand-computed cases, position-only GC, the literal insertion point, Eq 3.20 as applied, the
realistic cell (webs, arm_collision)."""

import numpy as np
import pytest

from cbtools.lfd.execution import evaluate as E
from cbtools.lfd.experiment import experiment as X
from cbtools.lfd.experiment import tables as T
from cbtools.lfd.gc.gc import build_gc
from cbtools.lfd.reproduce.refine import refine
from cbtools.lfd.reproduce.reproduce import reproduce
from cbtools.sim import ceiling as C

from lfd_synth import tube_demos


def _result(method, reason, refined=False):
    return E.TrialResult(method=method, trial=0, success=not reason, failure_reason=reason, collided_with="",
                         non_overlap_cm3=5.0 if reason != "unreachable" else float("nan"), threshold_cm3=30.0,
                         min_clearance_m=0.05, start=np.zeros(3), target=np.zeros(3), target_cell=(2, 0),
                         n_waypoints=10, n_unreachable=0, refined=refined)


def test_summary_counts_every_failure_category_by_hand():
    # 10 trials: 6 successes, 1 tile collision, 2 arm collisions, 1 unreachable; 3 refined
    reasons = [""] * 6 + ["collision", "arm_collision", "arm_collision", "unreachable"]
    rs = [_result("gcot", r, refined=i < 3) for i, r in enumerate(reasons)]
    s = E.summarize(rs)
    assert (s["trials"], s["successes"], s["collisions"], s["arm_collisions"], s["threshold"],
            s["unreachable"], s["refined"]) == (10, 6, 1, 2, 0, 1, 3)
    assert s["success_rate"] == pytest.approx(0.6)
    assert s["mean_non_overlap_cm3"] == pytest.approx(5.0)   # the unreachable one is not executed
    assert s["successes"] + s["collisions"] + s["arm_collisions"] + s["threshold"] + s["unreachable"] == 10


def test_table_shows_seed_rows_with_paper_counts_and_extra_rows_labelled():
    rs = {"gcot": [_result("gcot", "")] * 82 + [_result("gcot", "collision")] * 18,
          "gcot_refined": [_result("gcot_refined", "", True)] * 3}
    text = T.format_table({m: E.summarize(v) for m, v in rs.items()}, "realistic")
    row = next(line for line in text.splitlines() if line.startswith("GCOT "))
    # ours 82 / 18 = 82.0%, the paper's 82 / 100 = 82.0%, failures 18 collisions
    assert row.split()[1:4] == ["82", "18", "82.0%"] and "82/100" in row and "18/0/0/0, 0" in row
    extra = next(line for line in text.splitlines() if "refinement" in line)
    assert extra.startswith("+ ") and extra.rstrip().endswith(", 3") and "[realistic cell]" in text


def test_rows_and_trial_counts_of_the_protocol():
    cfg = X.ExperimentConfig()
    p1, p2 = cfg.methods()
    assert p1[:3] == X.PHASE1 and p2[:2] == X.PHASE2 and "gcot_refined" in p2
    assert cfg.trials(3) == 5 * 150 + 4 * 100
    bare = X.ExperimentConfig(refine=False, variants=False)
    assert bare.methods() == (X.PHASE1, X.PHASE2) and bare.trials(3) == 3 * 150 + 2 * 100
    assert set(X.POSITION_ONLY) == {"gc", "gct"} and X.ExperimentConfig().cell == "realistic"
    with pytest.raises(ValueError, match="cell"):
        X.ExperimentConfig(cell="loose")


def test_literal_insertion_point_is_the_global_minimum_area():
    demos = tube_demos(m=6, n=200, radius=0.05)
    # the tube narrows to 40% at s = 150 and to 20% at its very end
    s = np.linspace(0, 1, 200)
    scale = 1 - 0.6 * np.exp(-((s - 0.75) / 0.05) ** 2) - 0.8 * np.clip((s - 0.9) / 0.1, 0, 1)
    demos[..., :2] *= scale[None, :, None]
    lit = build_gc(demos, object_size=(0.1, 0.1, 0.01), insertion="min")
    assert lit.insertion_index == int(np.argmin(lit.areas)) >= 195
    with pytest.raises(ValueError, match="insertion"):
        build_gc(demos, insertion="lowest")


def test_refined_gc_still_contains_the_old_demos_and_eq_3_20_units():
    tube = build_gc(tube_demos(m=6, n=200, radius=0.05), object_size=(0.1, 0.1, 0.01))
    traj = reproduce(tube, tube.directrix[0], method="gco")
    obstacle = np.array([[[-0.08, -0.08, 0.45], [0.08, 0.08, 0.55]]])
    z = np.linspace(0, 1, 500)
    new = np.hstack([np.stack([0.2 * np.exp(-((z - 0.5) / 0.12) ** 2) + 0.01, np.zeros_like(z), z], 1),
                     np.tile([0, 0, 0, 1.0], (500, 1))])
    r = refine(tube, obstacle, new, traj, epsilon=0.0005)
    g2 = r.gc
    # every old demo's crossing of every cross-section of G'' lies inside its boundary
    loc = np.einsum("sji,msj->msi", g2.frames[:, :, :2], g2.section_points[:-1] - g2.directrix[None])
    theta = np.arctan2(loc[..., 1], loc[..., 0])
    rad = np.hypot(loc[..., 0], loc[..., 1])
    bound = np.stack([g2.radius_at(th, np.arange(g2.n)) for th in theta])
    assert (rad <= bound + 1e-3).all()
    # Eq 3.20 by hand: rho = n / |Gamma(1) D^m(1)| in 1/m; p_1 is 1 / rho metres from D^m(1)
    gap = np.linalg.norm(g2.directrix[1] - g2.demos[-1, 1, :3])
    assert r.rho == pytest.approx(200 / gap)
    assert np.linalg.norm(r.trajectory[1, :3] - g2.demos[-1, 1, :3]) == pytest.approx(gap / 200, rel=1e-6)


def test_position_only_ik_leaves_the_orientation_to_the_solver():
    from cbtools.lfd.execution.ik import IKConfig, IKSolver

    s = IKSolver(IKConfig())
    t = np.linspace(0, 1, 120)
    tile = np.c_[1.2 + 0.2 * t, 0.1 * t, 1.6 + 0.5 * t, np.zeros((120, 3)), np.ones(120)]
    full = s.solve(tile, tcp_z=C.GRIPPER_OFFSET)
    assert np.abs(full.q - s.solve(C.tool_from_tile(tile)).q).max() < 1e-5   # tcp_z = tool_from_tile
    free = s.solve(tile, position_only=True, tcp_z=C.GRIPPER_OFFSET)
    assert free.reachable.all() and free.pos_err.max() < 5e-4
    assert free.rot_err_deg[0] < 0.1                   # the start is the tile as held
    assert free.rot_err_deg.max() > 1.0                # later orientations are not held level
    got = C.tile_from_tool(s.fk(free.q))
    assert np.abs(got[:, :3] - tile[:, :3]).max() < 5e-4


def test_webs_leave_room_for_the_resting_tile_and_are_documented_heights():
    cell = C.site((2, 0), "realistic")
    webs = [b for b in cell.bars() if b.name.startswith("web_")]
    assert webs and {round(b.hi[2] - (C.GRID_Z - C.FLANGE_THICKNESS), 4) for b in webs} == {
        C.MAIN_TEE_HEIGHT, C.CROSS_TEE_HEIGHT}
    assert not C.tile_overlaps(cell.target_pose(), cell.boxes()).any()
    assert not any(b.name.startswith("web_") for b in C.site((2, 0), "simple").bars())
    assert C.CellSpec.from_dict(cell.to_dict()).webs


def test_arm_collision_is_its_own_failure_category():
    from cbtools.sim.ceiling_world import CeilingWorld

    cell = C.site((2, 0), "simple")
    up = np.zeros(6)
    up[1] = np.radians(-90)          # the arm straight up: link 2 through the grid, into the deck
    home = np.zeros(6)
    home[1], home[2] = np.radians(-90), np.radians(90)
    q = np.linspace(home, up, 30)
    with CeilingWorld(cell) as w:
        hit = E.arm_collision(w, q, E._replay(w, q))
        assert hit.startswith("link_") and "-" in hit
        free = E.arm_collision(w, q[:1], E._replay(w, q[:1]))
    trial = E.Trial("gco", 0, cell, q)
    r_arm = E.evaluate_trials([trial], E.EvalConfig(arm=True, settle_s=0.0))[0]
    r_tile = E.evaluate_trials([trial], E.EvalConfig(arm=False, settle_s=0.0))[0]
    assert r_arm.failure_reason in ("arm_collision", "collision") and r_tile.failure_reason != "arm_collision"
    if r_arm.failure_reason == "arm_collision":
        assert r_arm.collided_with == hit
    assert free == "" or free.startswith(("link_", "gripper"))
