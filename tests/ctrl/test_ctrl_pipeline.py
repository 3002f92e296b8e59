"""End to end: pipelines/ceiling_tile_ctrl_small.toml (every CTRL stage of issue 13 on tiny data),
Tables 3.3-3.5 with the CTRL rows, and the Rerun view of source / context / translated / executed."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


# A small pipeline: ~1 min quiet, several times that on a loaded 2-core machine.
@pytest.mark.timeout(900)
def test_small_ctrl_pipeline_prints_the_tables_and_views(tmp_path, cli):
    from cbtools.log import LogReader
    from cbtools.pipeline.runner import run_file

    runs = {r.name: r for r in run_file(ROOT / "pipelines" / "ceiling_tile_ctrl_small.toml", tmp_path,
                                        quiet=True)}
    assert all(r.status == "ran" for r in runs.values()), {n: r.status for n, r in runs.items()}
    assert {"videos", "ctrl", "policy"} <= set(runs)    # the names other tools read
    with LogReader(tmp_path / "tables.mcap") as r:       # the tables lfd-experiment printed
        out = "".join(m.msg.data for m in r.messages("/experiment/table"))
    for title in ("Table 3.3", "Iso view", "Bottom view", "Overall", "Table 3.4", "Table 3.5"):
        assert title in out, title
    table34 = out[out.index("Table 3.4"):out.index("Table 3.5")]
    assert "CTRL" in table34 and "71.3%" in table34          # our row beside the seed's
    assert "CTRL" in out[out.index("Table 3.5"):] and "66.0%" in out[out.index("Table 3.5"):]
    assert runs["tables"].figures["ctrl_success_%"] >= 0
    assert "ctrl_new_success_%" in runs["tables"].figures

    rrd = tmp_path / "ctrl.rrd"
    res = cli("view", tmp_path / "videos.mcap", tmp_path / "scenes1.mcap", tmp_path / "translated1.mcap",
              tmp_path / "trials1.mcap", "--save", rrd)
    assert res.returncode == 0, res.stderr
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    if rerun:
        text = subprocess.run([rerun, "rrd", "print", str(rrd)], capture_output=True, text=True,
                              timeout=120)
        text = text.stdout + text.stderr
        for prefix in ("/video/", "/scene/", "/translated/", "/executed/"):
            assert prefix in text, prefix
