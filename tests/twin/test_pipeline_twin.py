"""The reduced end-to-end run of pipelines/digital_twin.toml (CI: against $CBTOOLS_MQTT_BROKER)."""
import json
from pathlib import Path

from cbtools.log import LogReader
from cbtools.pipeline.runner import run_file

ROOT = Path(__file__).resolve().parents[2]


def test_digital_twin_small_prints_the_four_tables(tmp_path):
    runs = run_file(ROOT / "pipelines" / "digital_twin_small.toml", tmp_path, quiet=True)
    assert all(r.status == "ran" for r in runs)
    report = runs[-1].figures["report"]
    for title in ("Table 4.1", "Table 4.2", "Table 4.3", "Table 4.4"):
        assert title in report
    for row in ("MQTT (VtoV)", "ADS (VtoV)", "MQTT (VtoP)", "ADS (VtoP)"):
        assert row in report
    with LogReader(tmp_path / "tables.mcap") as r:
        results = json.loads(next(iter(r.messages(["/twin/report"]))).msg.data)
    assert len(results) == 8
    for res in results:
        assert res["messages"]["command"]["lost"] == 0, res["log"]
        assert res["messages"]["malformed"] == 0
    e1 = [r for r in results if r["run"]["trajectory"] == "random"][0]["joints"]["E1"]
    assert e1["max"] < 0.05                      # the track follows within 5 cm
