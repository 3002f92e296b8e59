"""Shared test helpers (a module with a unique name, so no test folder's conftest shadows it)."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "fixtures"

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


def run_cli(*args: str, cwd: Path | None = None, env: dict | None = None, timeout: float = 600):
    """Run the real `cbtools` executable (exit code, stdout, stderr as a user sees them).

    Past ``timeout`` seconds the test fails with one line saying so (the machine is too slow
    or too loaded for the bound), not with a subprocess traceback."""
    exe = Path(sys.executable).parent / "cbtools"
    try:
        return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True,
                              cwd=cwd, env={**os.environ, **(env or {})}, timeout=timeout)
    except subprocess.TimeoutExpired:
        import pytest

        shown = " ".join(str(a) for a in args)
        pytest.fail(f"`cbtools {shown}` did not finish within {timeout:g} s: this machine is too slow "
                    f"or too loaded for it (the bound is several times its time on a quiet 2-core "
                    f"machine); run it alone or with fewer workers (pytest -n 1)", pytrace=False)


def assert_clean_failure(r, *needles, out: Path | None = None) -> str:
    """Exit 2, exactly one sentence on stderr holding every needle, no traceback; with
    `out`, no output and no temporary file of a writer left. Returns the sentence."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    if out is not None:
        from cbtools.log.atomic import partials

        assert not out.exists()
        assert not out.with_name(out.name + ".partial").exists()
        assert not partials(out), partials(out)
    return lines[0]
