"""Pipeline runner: order, references, caching, --force, --set, failures."""

import pytest

from cbtools.errors import BadInput
from cbtools.pipeline.runner import run_file

from cbtest import ROOT


def test_quickstart_runs_then_caches(tmp_path):
    path = ROOT / "pipelines" / "quickstart.toml"
    runs = run_file(path, tmp_path, quiet=True)
    assert [(r.name, r.status) for r in runs] == [("arm", "ran"), ("camera", "ran"),
                                                  ("merged", "ran")]
    assert runs[2].figures == {"inputs": 2, "messages": 60 + 15 + 15}
    again = run_file(path, tmp_path, quiet=True)
    assert [r.status for r in again] == ["cached"] * 3
    assert again[2].figures == runs[2].figures
    changed = run_file(path, tmp_path, quiet=True, overrides=["camera.start_ns=1800000000"])
    assert [r.status for r in changed] == ["cached", "ran", "ran"]
    assert changed[2].figures["messages"] == 60 + 12 + 12
    forced = run_file(path, tmp_path, quiet=True, force=True)
    assert [r.status for r in forced] == ["ran"] * 3


def test_tampered_output_is_kept_unless_forced(tmp_path):
    """A file the runner did not write is the user's: refused without --force, rebuilt with."""
    path = ROOT / "pipelines" / "quickstart.toml"
    run_file(path, tmp_path, quiet=True)
    (tmp_path / "merged.mcap").write_bytes(b"edited by hand")
    with pytest.raises(BadInput, match="--force"):
        run_file(path, tmp_path, quiet=True)
    assert (tmp_path / "merged.mcap").read_bytes() == b"edited by hand"
    assert [r.status for r in run_file(path, tmp_path, quiet=True, force=True)] == ["ran"] * 3


def test_failing_stage_stops_with_its_message(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text('[[stage]]\nname = "a"\ncommand = "filter"\ninputs = ["missing.mcap"]\n'
                 '[[stage]]\nname = "b"\ncommand = "merge"\ninputs = ["@a"]\n')
    with pytest.raises(BadInput, match=r"stage 'a' \(filter\): .*missing.mcap: no such file"):
        run_file(p, tmp_path / "out", quiet=True)
    assert not (tmp_path / "out" / "b.mcap").exists()


@pytest.mark.parametrize("text,needle", [
    ('[[stage]]\ncommand = "nope"\n', "unknown stage 'nope'"),
    ('[[stage]]\nname = "a"\ncommand = "merge"\ninputs = ["@zzz"]\n', "names no earlier stage"),
    ("stage = 3\n", "expected one or more [[stage]]"),
    ("[[stage]\n", "not valid TOML"),
])
def test_bad_pipeline_files(tmp_path, text, needle):
    p = tmp_path / "p.toml"
    p.write_text(text)
    with pytest.raises(BadInput, match=needle.replace("[", r"\[").replace("]", r"\]")):
        run_file(p, tmp_path / "out", quiet=True)


def test_run_command_prints_summary(cli, tmp_path):
    r = cli("run", ROOT / "pipelines" / "quickstart.toml", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    assert "pipeline summary" in r.stdout and "merged" in r.stdout
