"""The protocol driver: units, determinism over workers, the table's layout."""

import numpy as np
import pytest

from cbtools.lfd.demos import expert
from cbtools.lfd.experiment import experiment as X
from cbtools.lfd.experiment import tables as T
from cbtools.sim import ceiling as C


@pytest.fixture(scope="module")
def demos():
    return [d.poses for d in expert.collect_demos(seed=0)]


def test_units_follow_the_protocol(demos):
    cfg = X.ExperimentConfig()
    gcs = X.build_gcs(demos, cfg)
    assert sorted(gcs) == sorted(C.DEMO_TARGETS)
    us = X.units(gcs, cfg, seed=0)
    p1 = [u for u in us if u.phase == 1]
    p2 = [u for u in us if u.phase == 2]
    assert len(p1) == 150 and len(p2) == 100                       # x3 and x2 methods
    assert len({u.target for u in p2}) == 10 and not {u.target for u in p2} & set(C.DEMO_TARGETS)
    assert len({tuple(u.start) for u in p2}) == 10
    # phase 1 starts lie on each GC's first cross-section plane
    for u in p1[:10]:
        g = gcs[u.gc_cell]
        assert abs(g.frames[0][:, 2] @ (u.start - g.directrix[0])) < 1e-9
    assert [u.first_index for u in p2] == list(range(100))


def test_same_results_on_one_and_two_workers(demos):
    out = []
    for procs in (1, 2):
        cfg = X.ExperimentConfig(starts=1, new_starts=1, new_targets=1, processes=procs, cell="simple",
                                 variants=False)
        res = X.run_experiment(demos, cfg, seed=0)
        out.append({m: [(r.trial, r.success, r.failure_reason, r.non_overlap_cm3, r.min_clearance_m, r.refined)
                        for r in rs] for m, rs in res.results.items()})
    assert out[0] == out[1]
    assert {m: len(v) for m, v in out[0].items()} == {"gco": 3, "gco1": 3, "gc": 3, "gcot": 1, "gct": 1,
                                                     "gcot_refined": 1}
    assert all(r[1] for r in out[0]["gco"])
    assert not out[0]["gcot"][0][5]                  # the seed's GCOT row is never refined
    assert out[0]["gcot_refined"][0][5]              # (3, 1): the duct makes it ask for a demonstration


def test_table_layout():
    s = {"trials": 150, "successes": 147, "success_rate": 0.98, "collisions": 3, "arm_collisions": 0,
         "threshold": 0, "unreachable": 0, "refined": 0}
    t = T.format_table({"gco": s, "gcot": {**s, "trials": 100, "successes": 95, "success_rate": 0.95,
                                           "collisions": 5, "refined": 30}})
    lines = t.splitlines()
    assert lines[0].startswith("Table 3.4") and "Success Rate" in lines[1]
    assert "147" in lines[2] and "98.0%" in lines[2]
    assert any(line.startswith("Table 3.5") for line in lines)
    assert "95.0%" in t and "82.0%" in t                 # ours beside the paper's


def test_target_cell_of_and_validation():
    assert X.target_cell_of(np.array([[1.21, -0.59, 2.2, 0, 0, 0, 1]])) == (2, -1)
    with pytest.raises(ValueError, match="new_targets"):
        X.ExperimentConfig(new_targets=11)
    with pytest.raises(ValueError, match="processes"):
        X.ExperimentConfig(processes=0)
