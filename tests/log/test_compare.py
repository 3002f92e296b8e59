"""compare_logs: what a golden-file test accepts as the same output."""

from __future__ import annotations

import json

from cbtools.log import LogWriter
from cbtools.log.compare import compare_logs


def _log(path, attachment: bytes, media_type: str = "application/json"):
    with LogWriter(path) as w:
        w.write("/x", "std_msgs/msg/String", {"data": "a"}, log_time_ns=1)
        w.attach("a.json", attachment, media_type)
    return path


def test_json_attachments_compare_as_data_within_the_tolerance(tmp_path):
    a = _log(tmp_path / "a.mcap", json.dumps({"k": [0.1 + 0.2, 2]}).encode())
    b = _log(tmp_path / "b.mcap", json.dumps({"k": [0.3, 2]}).encode())
    assert compare_logs(a, b, 1e-9) == []
    far = _log(tmp_path / "c.mcap", json.dumps({"k": [0.31, 2]}).encode())
    assert compare_logs(a, far, 1e-9) == [
        "attachment a.json.k[0]: 0.30000000000000004 != 0.31 (tolerance 1e-09)"]
    keys = _log(tmp_path / "d.mcap", json.dumps({"j": [0.3, 2]}).encode())
    assert compare_logs(a, keys, 1e-9) == ["attachment a.json: keys ['k'] != ['j']"]


def test_other_attachments_must_match_byte_for_byte(tmp_path):
    a = _log(tmp_path / "a.mcap", b"\x00\x01", "application/octet-stream")
    b = _log(tmp_path / "b.mcap", b"\x00\x02", "application/octet-stream")
    assert compare_logs(a, b, 1.0) == ["attachment a.json differs"]
    assert compare_logs(a, a, 0.0) == []
