"""The reduced end-to-end run of pipelines/digital_twin.toml (CI: against $CBTOOLS_MQTT_BROKER)."""
import json
from pathlib import Path

import pytest

from cbtools.log import LogReader
from cbtools.pipeline.runner import run_file

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.timeout(900)  # a few minutes of real twin runs; longer on a loaded machine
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
    assert "Algorithm 5 (PCA) under an injected fault" in report
    assert len(results) == 9
    healthy = [r for r in results if r["run"].get("fault", "none") == "none"]
    assert len(healthy) == 8
    for res in results:
        assert res["lag_compensated"] is False and "compensated" not in res   # the seed's definition
        assert res["messages"]["malformed"] == 0
    for res in healthy:
        assert res["messages"]["command"]["lost"] == 0, res["log"]
    e1 = next(r for r in healthy if r["run"]["trajectory"] == "random")["joints"]["E1"]
    assert e1["avg"] < 0.05 and e1["max"] < 0.25  # the track follows (lag and stalls included: the seed's definition)
    # Table 4.1: one value per trajectory run (4 VtoV runs: x, y, z, triangle; 2 VtoP runs)
    for r in healthy:
        if r["run"]["peer"] == "virtual":
            assert r["transmission_ms"]["runs"] == 4, r["log"]
        elif r["run"]["trajectory"] == "x":
            assert r["transmission_ms"]["runs"] == 2, r["log"]
    # reach at the seed's 100 Hz (CI: its first 5 s, 500 commands), the robot's own record far denser
    reach = [r for r in healthy if r["run"]["trajectory"] == "reach"]
    assert len(reach) == 2
    assert all(r["samples"]["virtual"] == 500 and r["samples"]["physical"] > 5 * 500 for r in reach)
    # the fault-injected run: frames are lost, the PCA fires and holds the discrepancy near 0.1 rad
    on = next(r for r in results if r["run"].get("fault") == "drop")
    assert on["pca"]["triggers"] > 0 and on["pca"]["replans"] >= 1
    assert on["messages"]["fault_dropped"] > 0
    assert max(e["max"] for n, e in on["joints"].items() if n != "E1") < 0.15
