"""Shared fixtures: the golden-file harness (`pytest --update-golden` rewrites goldens)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "fixtures"
os.environ.setdefault("RERUN_ANALYTICS", "0")


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite fixtures/<stage>/golden.mcap from the current code")


@dataclass
class GoldenCase:
    folder: Path
    stage: str
    inputs: list[Path]
    params: dict
    seed: int | None
    tolerance: float

    @classmethod
    def load(cls, folder: Path) -> GoldenCase:
        spec = tomllib.loads((folder / "params.toml").read_text()) \
            if (folder / "params.toml").is_file() else {}
        names = spec.get("inputs")
        inputs = [folder / n for n in names] if names else \
            sorted(p for p in folder.glob("input*") if not p.name.endswith(".partial"))
        return cls(folder, spec.get("stage", folder.name), inputs, spec.get("params", {}),
                   spec.get("seed"), float(spec.get("tolerance", 1e-9)))


def golden_folders() -> list[Path]:
    return sorted(p.parent for p in FIXTURES.glob("*/golden.mcap")) + \
        sorted(p for p in FIXTURES.iterdir() if p.is_dir() and (p / "params.toml").is_file()
               and not (p / "golden.mcap").exists())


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


def run_cli(*args: str, cwd: Path | None = None, env: dict | None = None):
    """Run the real `cbtools` executable (exit code, stdout, stderr as a user sees them)."""
    exe = Path(sys.executable).parent / "cbtools"
    return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, **(env or {})}, timeout=600)


@pytest.fixture
def cli():
    return run_cli
