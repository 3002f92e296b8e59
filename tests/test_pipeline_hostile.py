"""Pipelines given wrong or hostile input: every mistake is exit 2 and one sentence naming the
stage and key; the runner never overwrites a file it did not write without --force."""

from __future__ import annotations

import json
import os
import shutil

import pytest

from cbtools.errors import BadInput
from cbtools.log import LogReader
from cbtools.log.atomic import partials
from cbtools.pipeline.runner import run_file

from cbtest import FIXTURES, run_cli
from cbtest import assert_clean_failure as _one_line_exit_2

STANDARD = FIXTURES / "log" / "standard.mcap"


def _main(capsys, *args):
    """The CLI in process (same error boundary as the executable): (exit code, stderr)."""
    from cbtools.cli import main

    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    return exc.value.code, capsys.readouterr().err


def _filter_stage(name="arm", extra=""):
    return (f'[[stage]]\nname = "{name}"\ncommand = "filter"\ninputs = ["{STANDARD}"]\n'
            f'{extra}[stage.params]\ninclude = ["/joint_states"]\n')


@pytest.mark.parametrize("text,needles", [
    ('[[stage]]\nname = "a"\ncommand = "filter"\noutput = "../../x.mcap"\n',
     ["stage 1", "unknown key(s) output", "<out>/<name>.mcap"]),
    ('[[stage]]\nname = "a"\ncommand = "filter"\nseed = "zero"\n',
     ["stage 'a'", "'seed' must be a non-negative integer", "a string ('zero')"]),
    ('[[stage]]\nname = "a"\ncommand = "filter"\nseed = -1\n', ["stage 'a'", "'seed'"]),
    ('[[stage]]\nname = "a"\ncommand = "filter"\nseed = true\n', ["stage 'a'", "'seed'"]),
    ('[[stage]]\nname = "a"\ncommand = "filter"\ninputs = 5\n',
     ["stage 'a'", "'inputs' must be an array", "an integer (5)"]),
    ('[[stage]]\nname = "a"\ncommand = "filter"\ninputs = ["x.mcap", 3]\n',
     ["stage 'a'", "'inputs' item 2", "an integer (3)"]),
    ('[[stage]]\nname = "a"\ncommand = "filter"\ninputs = [""]\n', ["stage 'a'", "'inputs' item 1"]),
    ('[[stage]]\nname = "a"\ncommand = "filter"\nparams = 3\n',
     ["stage 'a'", "'params' must be a table", "an integer (3)"]),
    ('[[stage]]\nname = 5\ncommand = "filter"\n', ["stage 1", "'name' must be a string"]),
    ('[[stage]]\nname = "a"\ncommand = 5\n', ["stage 1", "'command' must be a stage name"]),
    ('[[stage]]\ncommand = ["filter"]\n', ["stage 1", "'command'", "an array"]),
    ("stage = [1, 2]\n", ["stage 1", "expected a [[stage]] table", "an integer (1)"]),
    ('stage = ["filter"]\n', ["stage 1", "expected a [[stage]] table"]),
    ('[[stage]]\nname = "../evil"\ncommand = "filter"\n', ["stage 1", "plain word"]),
    ('[[stage]]\nname = "a/b"\ncommand = "filter"\n', ["stage 1", "plain word"]),
    ('[[stage]]\ncommand = "../../etc/x"\n', ["stage 1", "plain word"]),
    ('[[stage]]\nname = "A"\ncommand = "filter"\n[[stage]]\nname = "a"\ncommand = "merge"\n',
     ["stage 2", "already used"]),
    ('description = 5\n[[stage]]\ncommand = "filter"\n', ["'description' must be a string"]),
    ('[[stages]]\ncommand = "filter"\n', ["unknown top-level key(s) stages"]),
])
def test_bad_stage_tables_are_named(tmp_path, capsys, text, needles):
    p = tmp_path / "p.toml"
    p.write_text(text)
    victim = tmp_path / "x.mcap"
    victim.write_bytes(b"mine")
    code, err = _main(capsys, "run", p, "--out", tmp_path / "out" / "deep")
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(p) in lines[0], err
    for n in needles:
        assert n in lines[0], lines[0]
    assert victim.read_bytes() == b"mine"


def test_output_key_cannot_overwrite_a_file_via_cli(tmp_path):
    mine = tmp_path / "notes.mcap"
    shutil.copyfile(STANDARD, mine)
    before = mine.read_bytes()
    p = tmp_path / "p.toml"
    p.write_text(_filter_stage(extra=f'output = "{mine}"\n'))
    r = run_cli("run", p, "--out", tmp_path / "out")
    _one_line_exit_2(r, "unknown key(s) output")
    assert mine.read_bytes() == before


def test_a_single_string_input_is_one_input(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(f'[[stage]]\nname = "arm"\ncommand = "filter"\ninputs = "{STANDARD}"\n')
    runs = run_file(p, tmp_path / "out", quiet=True)
    assert [r.status for r in runs] == ["ran"]
    with LogReader(tmp_path / "out" / "arm.mcap") as r:
        assert r.provenance()["inputs"][0]["path"] == str(STANDARD)


@pytest.mark.parametrize("item,needle", [
    ("arm.seed=abc", "seed of stage 'arm' must be a non-negative integer"),
    ("arm.seed=1.5", "seed of stage 'arm'"),
    ("arm.seed=-3", "seed of stage 'arm'"),
    ("arm.inputs=['/etc/passwd']", "only a stage's seed and params can be set"),
    ("nope.seed=1", "has no stage 'nope'"),
    ("arm", "expected STAGE.KEY=VALUE"),
])
def test_bad_set_values(tmp_path, capsys, item, needle):
    p = tmp_path / "p.toml"
    p.write_text(_filter_stage())
    code, err = _main(capsys, "run", p, "--out", tmp_path / "out", "--set", item)
    assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err, err


def test_set_params_prefix_and_seed(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(_filter_stage())
    runs = run_file(p, tmp_path / "out", quiet=True,
                    overrides=["arm.params.include=['/tf']", "arm.seed=7"])
    with LogReader(runs[0].output) as r:
        assert r.topics() == ["/tf"] and r.provenance()["seed"] == "7"


def test_pipeline_file_that_is_not_a_pipeline(tmp_path, capsys):
    # an MCAP passed by mistake: one sentence, through the real executable
    r = run_cli("run", STANDARD, "--out", tmp_path / "out")
    _one_line_exit_2(r, str(STANDARD), "is an MCAP log")
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage" * 10)
    code, err = _main(capsys, "run", binary, "--out", tmp_path / "out")
    assert code == 2 and "not UTF-8" in err, err
    code, err = _main(capsys, "run", tmp_path, "--out", tmp_path / "out")
    assert code == 2 and "is a directory, expected a pipeline .toml file" in err, err
    code, err = _main(capsys, "run", tmp_path / "missing.toml", "--out", tmp_path / "out")
    assert code == 2 and "no such pipeline file" in err, err
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    code, err = _main(capsys, "run", deep, "--out", tmp_path / "out")
    assert code == 2 and "not valid TOML" in err, err
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + _filter_stage().encode())
    assert [r.status for r in run_file(bom, tmp_path / "bom_out", quiet=True)] == ["ran"]


def test_bad_out_directories(tmp_path, capsys):
    p = tmp_path / "p.toml"
    p.write_text(_filter_stage())
    a_file = tmp_path / "a_file"
    a_file.write_text("mine")
    r = run_cli("run", p, "--out", a_file)
    _one_line_exit_2(r, str(a_file), "is a file, expected a directory")
    assert a_file.read_text() == "mine"
    code, err = _main(capsys, "run", p, "--out", a_file / "sub")
    assert code == 2 and "cannot create the directory" in err, err
    code, err = _main(capsys, "run", p, "--out", "/proc/cbtools_never")
    assert code == 2 and "/proc/cbtools_never" in err, err
    out = tmp_path / "out"
    out.mkdir()
    (out / ".cache").symlink_to(tmp_path)
    code, err = _main(capsys, "run", p, "--out", out)
    assert code == 2 and ".cache is not a directory" in err, err


def test_users_own_file_in_out_needs_force(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(_filter_stage())
    out = tmp_path / "out"
    out.mkdir()
    mine = out / "arm.mcap"
    mine.write_bytes(b"my own recording")
    r = run_cli("run", p, "--out", out)
    _one_line_exit_2(r, "stage 'arm'", str(mine), "--force")
    assert mine.read_bytes() == b"my own recording"
    r = run_cli("run", p, "--out", out, "--force")
    assert r.returncode == 0, r.stderr
    with LogReader(mine) as reader:
        assert reader.topics() == ["/joint_states"]


def test_runner_replaces_only_what_it_wrote(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(_filter_stage())
    out = tmp_path / "out"
    assert [r.status for r in run_file(p, out, quiet=True)] == ["ran"]
    # its own output, with new params: replaced without --force
    runs = run_file(p, out, quiet=True, overrides=["arm.include=['/tf']"])
    assert [r.status for r in runs] == ["ran"]
    # edited by hand afterwards: the user's now, kept without --force
    (out / "arm.mcap").write_bytes(b"edited by hand")
    with pytest.raises(BadInput, match=r"stage 'arm' \(filter\): .*arm.mcap exists and is not "
                                       r"the output this runner wrote .*--force"):
        run_file(p, out, quiet=True)
    assert (out / "arm.mcap").read_bytes() == b"edited by hand"
    assert [r.status for r in run_file(p, out, quiet=True, force=True)] == ["ran"]
    assert [r.status for r in run_file(p, out, quiet=True)] == ["cached"]


@pytest.mark.parametrize("content", [b"{not json", b"\xff\xfe", b"[1, 2]", b'{"key": 5}',
                                     b"[" * 100000, b""])
def test_corrupt_cache_record_is_no_cache(tmp_path, content):
    p = tmp_path / "p.toml"
    p.write_text(_filter_stage())
    out = tmp_path / "out"
    run_file(p, out, quiet=True)
    record = out / ".cache" / "arm.json"
    record.write_bytes(content)
    # not a record: the output there can no longer be told from the user's, so --force
    with pytest.raises(BadInput, match="--force"):
        run_file(p, out, quiet=True)
    (out / "arm.mcap").unlink()
    assert [r.status for r in run_file(p, out, quiet=True)] == ["ran"]
    assert json.loads(record.read_text())["key"]
    assert [r.status for r in run_file(p, out, quiet=True)] == ["cached"]


def test_cache_record_is_written_atomically(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(_filter_stage())
    out = tmp_path / "out"
    (out / ".cache").mkdir(parents=True)
    victim = tmp_path / "victim"
    victim.write_text("keep")
    (out / ".cache" / "arm.json.partial").symlink_to(victim)
    run_file(p, out, quiet=True)
    record = out / ".cache" / "arm.json"
    assert record.is_file() and not record.is_symlink()
    assert json.loads(record.read_text())["output_sha256"]
    assert victim.read_text() == "keep"
    assert partials(record) == [] and partials(out / "arm.mcap") == []
    assert sorted(os.listdir(out / ".cache")) == ["arm.json", "arm.json.partial"]


def test_set_errors_never_show_a_url_password(tmp_path):
    from cbtools.errors import BadInput
    from cbtools.pipeline.spec import load_pipeline

    p = tmp_path / "p.toml"
    p.write_text('[[stage]]\nname = "a"\ncommand = "merge"\ninputs = ["x.mcap"]\n')
    with pytest.raises(BadInput) as e:
        load_pipeline(p, ["nostage.broker=mqtts://user:hunter2@host:8883"])
    assert "hunter2" not in str(e.value) and "user:***@host" in str(e.value)
