"""Shared fixtures: the golden-file harness (`pytest --update-golden` rewrites goldens)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from cbtest import FIXTURES, ROOT, GoldenCase, golden_folders, run_cli  # noqa: F401

os.environ.setdefault("RERUN_ANALYTICS", "0")


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite fixtures/<stage>/golden.mcap from the current code")


@pytest.fixture
def golden(request, tmp_path):
    """golden(folder): run the folder's stage, compare with golden.mcap (or rewrite it)."""
    from cbtools.log.compare import compare_logs
    from cbtools.stage import run_stage

    update = request.config.getoption("--update-golden")

    def check(folder: Path) -> None:
        case = GoldenCase.load(folder)
        out = tmp_path / "out.mcap"
        run_stage(case.stage, case.inputs, out, case.params, seed=case.seed)
        target = folder / "golden.mcap"
        if update or not target.exists():
            if not update:
                pytest.fail(f"{target} is missing: run pytest --update-golden to create it")
            shutil.copyfile(out, target)
            return
        problems = compare_logs(out, target, case.tolerance)
        assert not problems, f"{case.stage} differs from {target}:\n" + "\n".join(problems)

    return check


@pytest.fixture
def cli():
    return run_cli
