"""Small collected/annotated logs shared by the pose tests (imported as fixtures; not a
conftest.py, whose module name would shadow tests/conftest.py)."""

from __future__ import annotations

import pytest

SMALL = dict(machine="excavator", frames=32, size=64, triggers=8, imu_rate=20.0, joint_rate=10.0)


@pytest.fixture(scope="session")
def collected(tmp_path_factory):
    """An excavator log: 4 runs (stationary, drone45, drone70, drone90) of 8 frames, 64 px."""
    from cbtools.stage import run_stage

    out = tmp_path_factory.mktemp("pose") / "collected.mcap"
    run_stage("collect-excavator", [], out, SMALL, seed=5)
    return out


@pytest.fixture(scope="session")
def annotated(collected):
    from cbtools.stage import run_stage

    out = collected.with_name("annotated.mcap")
    run_stage("annotate", [collected], out, {"val_fraction": 0.25}, seed=0)
    return out
