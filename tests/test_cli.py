"""The generic commands as a user runs them: info, export, view, filter, merge, errors."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import polars as pl
import pytest

from cbtest import FIXTURES

STANDARD = FIXTURES / "log" / "standard.mcap"
STANDARD_TOPICS = ["/camera/camera_info", "/camera/image", "/camera/image/compressed", "/imu",
                   "/joint_states", "/status", "/tf", "/tool/pose"]


def test_info_json_shows_channels_and_provenance(cli):
    r = cli("info", STANDARD, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert [c["topic"] for c in info["channels"]] == STANDARD_TOPICS
    assert info["message_count"] == 160 and info["duration_s"] == pytest.approx(1.9)
    assert info["provenance"]["stage"] == "sample"
    assert info["attachments"] == [{"name": "config.json", "media_type": "application/json",
                                    "bytes": 16}]
    human = cli("info", STANDARD)
    assert "provenance" in human.stdout and "sensor_msgs/msg/JointState" in human.stdout


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_export(cli, tmp_path, fmt):
    out = tmp_path / f"js.{fmt}"
    r = cli("export", STANDARD, "--topic", "/joint_states", "--format", fmt, "-o", out)
    assert r.returncode == 0, r.stderr
    df = pl.read_parquet(out) if fmt == "parquet" else pl.read_csv(out)
    assert df.height == 20 and df.columns[0] == "log_time"
    if fmt == "csv":
        assert "position_5" in df.columns
    else:
        assert df["position"].list.len().to_list() == [6] * 20


def test_view_save_writes_rrd_headless(cli, tmp_path):
    out = tmp_path / "x.rrd"
    r = cli("view", STANDARD, "--save", out)
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 10_000 and not (tmp_path / "x.rrd.partial").exists()
    again = cli("view", STANDARD, "--save", out)
    assert again.returncode == 2 and "--force" in again.stderr


def _rerun():
    exe = Path(sys.executable).parent / "rerun"
    return str(exe) if exe.exists() else shutil.which("rerun")


def test_rerun_decodes_every_standard_channel_semantically(tmp_path):
    """`rerun mcap convert` with the raw fallback off: each standard topic still yields
    semantic archetypes (not only the McapChannel/McapSchema description)."""
    rrd = tmp_path / "std.rrd"
    subprocess.run([_rerun(), "mcap", "convert", str(STANDARD), "-o", str(rrd),
                    "--disable-raw-fallback"], check=True, capture_output=True, timeout=120)
    printed = subprocess.run([_rerun(), "rrd", "print", str(rrd)], check=True,
                             capture_output=True, text=True, timeout=120).stdout
    semantic: dict[str, set] = {}
    for line in printed.splitlines():
        if " - /" not in line or "data columns:" not in line:
            continue
        entity = line.split(" - ", 1)[1].split(" - ")[0].strip()
        cols = line.split("data columns: [", 1)[1].rstrip("]").split()
        kinds = {c.split(":")[0] for c in cols} - {"McapChannel", "McapSchema"}
        for topic in STANDARD_TOPICS:
            if (entity == topic or entity.startswith(topic + "/")) and kinds:
                semantic.setdefault(topic, set()).update(kinds)
    assert sorted(semantic) == STANDARD_TOPICS, printed
    assert "Pinhole" in semantic["/camera/camera_info"]
    assert "Transform3D" in semantic["/tf"] and "Scalars" in semantic["/joint_states"]


def test_filter_and_merge_round_trip(cli, tmp_path):
    a, b, m = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "m.mcap"
    assert cli("filter", STANDARD, "-o", a, "--include", "/tf").returncode == 0
    assert cli("filter", STANDARD, "-o", b, "--include", "/imu", "--end", "1400000000").returncode == 0
    r = cli("merge", a, b, "-o", m)
    assert r.returncode == 0, r.stderr
    info = json.loads(cli("info", m, "--json").stdout)
    assert {c["topic"]: c["count"] for c in info["channels"]} == {"/imu": 5, "/tf": 20}
    assert info["provenance"]["stage"] == "merge"
    assert len(info["provenance"]["inputs"]) == 2


def test_help_is_fast_and_does_not_import_torch():
    code = ("import sys\nfrom cbtools.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\nassert 'torch' not in sys.modules, 'torch imported'\n"
            "assert 'pybullet' not in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_help_groups_the_commands_by_study(cli):
    """`cbtools --help`: the generic commands, then one panel per study, in the thesis' order."""
    r = cli("--help", env={"COLUMNS": "120", "NO_COLOR": "1"})
    assert r.returncode == 0, r.stderr
    panels = [ln.split("─ ", 1)[1].split(" ─", 1)[0] for ln in r.stdout.splitlines()
              if ln.startswith("╭─ ")]
    assert panels == ["Options", "Logs", "Pipelines", "Pose (Ch. 2)", "LfD (Ch. 3)",
                      "CTRL (Ch. 3)", "Twin (Ch. 4)"], panels
    members: dict[str, list[str]] = {}
    panel = None
    for ln in r.stdout.splitlines():
        if ln.startswith("╭─ "):
            panel = ln.split("─ ", 1)[1].split(" ─", 1)[0]
        elif ln.startswith("│ ") and ln[2] != " ":
            members.setdefault(panel, []).append(ln[2:].split()[0])
    assert members["Logs"] == ["info", "export", "view", "filter", "merge"]
    assert members["Pipelines"] == ["run", "stages"]
    assert {"annotate", "train-2d", "fuse"} <= set(members["Pose (Ch. 2)"])
    assert {"align", "gc", "lfd-experiment"} <= set(members["LfD (Ch. 3)"])
    assert {"train-ctrl", "run-ctrl"} <= set(members["CTRL (Ch. 3)"])
    assert members["Twin (Ch. 4)"] == ["twin"]
    assert "<bool>" not in r.stdout
