"""Stage commands are derived from their configs: flags, pipeline keys and `stages` agree.

`tests/data/cli_flags_before.json` is every command's parameters as they were before the
commands were derived (written by tests/cli_snapshot.py): no flag a user had may change its
name, kind or default, or disappear.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from cbtest import ROOT
from cli_snapshot import snapshot

BEFORE = json.loads((ROOT / "tests" / "data" / "cli_flags_before.json").read_text())
# Config fields that are not a flag of the same name, and why.
NOT_FLAGS = {("twin run", "qos"): "--qos1 (a switch) sets qos 1"}


@pytest.fixture(scope="module")
def now():
    return snapshot()


@pytest.mark.parametrize("command", sorted(BEFORE))
def test_every_flag_users_had_is_unchanged(now, command):
    assert command in now, f"command '{command}' is gone"
    current = {p["name"]: p for p in now[command]}
    for before in BEFORE[command]:
        p = current.get(before["name"])
        assert p is not None, f"{command}: {before['opts']} is gone"
        # A switch may gain its negative (--force -> --force/--no-force); nothing else changes.
        assert set(before["secondary"]) <= set(p["secondary"]), f"{command}: {before['opts']}"
        assert {**p, "secondary": before["secondary"]} == before, \
            f"{command} {before['opts']}: was {before}, now {p}"


def _stage_commands():
    import typer

    from cbtools.cli import app

    out = {}

    def walk(group, prefix):
        for info in group.registered_commands:
            cb = info.callback
            if hasattr(cb, "stage"):
                out[" ".join(prefix + [info.name])] = cb
        for sub in group.registered_groups:
            walk(sub.typer_instance, prefix + [sub.name])

    walk(app, [])
    assert isinstance(app, typer.Typer)
    return out


def test_each_command_runs_its_stage_with_the_config_it_was_built_from(now):
    from cbtools.stage import all_stages

    stages = all_stages()
    commands = _stage_commands()
    assert len(commands) >= 14, sorted(commands)
    for name, cb in commands.items():
        spec = stages[cb.stage]
        assert spec.config is cb.config, f"{name}: built from {cb.config}, runs {spec.config}"
        flags = {p["name"] for p in now[name]}
        for f in dataclasses.fields(spec.config):
            if (name, f.name) in NOT_FLAGS:
                continue
            assert f.name in flags, f"{name}: config field {f.name} has no flag"


def test_stages_lists_the_same_fields(cli):
    from cbtools.stage import all_stages

    r = cli("stages")
    assert r.returncode == 0, r.stderr
    lines = {ln.split()[0]: ln for ln in r.stdout.splitlines() if ln.strip()}
    for name, spec in all_stages().items():
        if not spec.fn.__module__.startswith("cbtools."):
            continue  # a stage another test registered in this process
        for f in dataclasses.fields(spec.config):
            assert f.name in lines[name], f"cbtools stages: {name} lacks {f.name}"


def test_help_comes_from_the_field_docstring(cli):
    r = cli("gc", "--help", env={"COLUMNS": "300", "NO_COLOR": "1"})
    assert r.returncode == 0
    assert "Samples of each closed cross-section spline." in r.stdout


def test_a_flag_of_the_wrong_kind_is_one_sentence(cli, tmp_path):
    r = cli("collect-demos", "-o", tmp_path / "x.mcap", "--per-target", "nan")
    assert r.returncode == 2
    r = cli("align", ROOT / "fixtures" / "log" / "standard.mcap", "-o", tmp_path / "x.mcap",
            "--epsilon", "nan")
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "epsilon" in lines[0] and "finite" in lines[0], r.stderr
    assert not list(tmp_path.iterdir())


def test_pipeline_keys_are_checked_like_flags(tmp_path):
    from cbtools.errors import BadInput
    from cbtools.pipeline.runner import run_file

    p = tmp_path / "p.toml"
    p.write_text('[[stage]]\nname = "a"\ncommand = "align"\ninputs = ["x.mcap"]\n'
                 '[stage.params]\nn = "many"\n')
    (tmp_path / "x.mcap").write_bytes(b"")
    with pytest.raises(BadInput, match=r"n: expected an integer, got 'many'"):
        run_file(p, tmp_path / "out", quiet=True)
    p.write_text('[[stage]]\nname = "a"\ncommand = "filter"\ninputs = ["x.mcap"]\n'
                 '[stage.params]\ninclude = "/tf"\n')
    with pytest.raises(BadInput, match=r"include: expected a list, got the string '/tf'"):
        run_file(p, tmp_path / "out", quiet=True)


# --- Help a user reads once (issue 23) ------------------------------------------------------

def _help(*args: str) -> str:
    """`cbtools ARGS --help` as printed, unwrapped (in-process: 40 commands in a second)."""
    from typer.testing import CliRunner

    from cbtools.cli import app

    r = CliRunner().invoke(app, [*args, "--help"],
                           env={"TERMINAL_WIDTH": "2000", "COLUMNS": "2000", "NO_COLOR": "1"})
    assert r.exit_code == 0, r.output
    return r.output


def _all_commands():
    """(command path, callback) of every command, as declared (help texts unescaped)."""
    from cbtools.cli import app

    def walk(group, prefix):
        for info in group.registered_commands:
            yield prefix + [info.name or info.callback.__name__.replace("_", "-")], info.callback
        for sub in group.registered_groups:
            yield from walk(sub.typer_instance, prefix + [sub.name])

    return list(walk(app, []))


def _norm(text: str) -> str:
    return " ".join(text.replace("│", " ").split())


def test_help_shows_every_help_text_as_written():
    """What the source says is what --help shows: `[x, y, z, rot_scale * q]` and
    `mqtt://[user@]host` are text, not Rich markup that swallows them."""
    import inspect

    commands = _all_commands()
    assert len(commands) >= 35
    for path, cb in commands:
        shown = _norm(_help(*path))
        first = inspect.getdoc(cb).split("\n\n")[0]
        assert _norm(first) in shown, (path, first)
        for p in inspect.signature(cb).parameters.values():
            text = getattr(p.default, "help", None)
            if text and not getattr(p.default, "hidden", False):
                assert _norm(text) in shown, (path, p.name, text)
    assert "[x, y, z, rot_scale * q]" in _help("align")
    assert "mqtt://[user@]host[:port]" in _help("twin", "run")


def test_switches_read_as_switches_and_refuse_a_value(cli, tmp_path):
    align = _help("align")
    for line in ("--force --no-force Overwrite an existing output.",
                 "--quiet -q --no-quiet No progress bar."):
        assert line in _norm(align), align
    assert "<bool>" not in align and "BOOLEAN" not in align
    assert "--passthrough --no-passthrough Copy every input message" in _norm(_help("annotate"))
    for args in (["align", ROOT / "fixtures" / "log" / "standard.mcap"],
                 ["annotate", ROOT / "fixtures" / "log" / "standard.mcap"]):
        out = tmp_path / "x.mcap"
        r = cli(*args, "-o", out, "--force", "true", env={"COLUMNS": "300", "NO_COLOR": "1"})
        assert r.returncode == 2, r.stderr
        assert "--force is a switch and takes no value: write --force (or --no-force), " \
               "not '--force true'." in _norm(r.stderr), r.stderr
        assert not out.exists()


def test_metavars_are_click_style_caps():
    import re

    align = _help("align")
    assert "Usage: cbtools align [OPTIONS] INPUTS..." in align
    assert "INPUTS... PATH Demonstration logs" in _norm(align)
    assert "--epsilon FLOAT RDP tolerance" in _norm(align)
    assert "--n INTEGER Points per aligned" in _norm(align)
    assert "--output -o PATH Output MCAP log." in _norm(align)
    assert "Usage: cbtools info [OPTIONS] LOG" in _help("info")
    assert "--cell [realistic|simple] Cell model" in _norm(_help("collect-demos"))
    for path, _ in _all_commands():
        shown = _help(*path)
        assert not re.search(r"<(bool|int|float|str|path|list\[)", shown), (path, shown)
        assert not re.search(r"\{[a-z_]+\}", shown.split("\n\n")[0] + shown), path
