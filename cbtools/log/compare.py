"""Compare two logs message by message (golden-file tests, and anyone checking a rerun)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from cbtools.log.message import Message
from cbtools.log.reader import LogReader

# Provenance keys that differ between runs of the same stage on the same inputs.
VOLATILE_PROVENANCE = ("start_time", "end_time", "cbtools_version")


def _diff(a, b, path: str, tol: float, out: list[str]) -> None:
    if len(out) > 20:
        return
    if isinstance(a, Message) and isinstance(b, Message):
        if a._type != b._type:
            out.append(f"{path}: type {a._type} != {b._type}")
            return
        for name in a.__slots__:
            _diff(getattr(a, name), getattr(b, name), f"{path}.{name}", tol, out)
        return
    if isinstance(a, (np.ndarray, list, tuple)) and isinstance(b, (np.ndarray, list, tuple)):
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} != {len(b)}")
            return
        if isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype.kind in "fiub":
            bad = ~np.isclose(a, b, rtol=0, atol=tol, equal_nan=True) if a.dtype.kind == "f" \
                else a != b
            if bad.any():
                i = int(np.argmax(bad))
                out.append(f"{path}[{i}]: {a[i]!r} != {b[i]!r} (tolerance {tol})")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _diff(x, y, f"{path}[{i}]", tol, out)
        return
    if isinstance(a, dict) and isinstance(b, dict):
        if sorted(a) != sorted(b):
            out.append(f"{path}: keys {sorted(a)} != {sorted(b)}")
            return
        for key in sorted(a):
            _diff(a[key], b[key], f"{path}.{key}", tol, out)
        return
    if isinstance(a, float) or isinstance(b, float):
        if not (math.isclose(a, b, rel_tol=0, abs_tol=tol) or (math.isnan(a) and math.isnan(b))):
            out.append(f"{path}: {a!r} != {b!r} (tolerance {tol})")
        return
    if a != b:
        out.append(f"{path}: {a!r} != {b!r}")


def _diff_attachment(a, b, tol: float, out: list[str]) -> None:
    """Bytes must match, except JSON, which is compared as data (floats within `tol`): the
    last digit a float prints with may change with the numpy build, the numbers do not."""
    if a.media_type != b.media_type:
        out.append(f"attachment {a.name}: media type {a.media_type} != {b.media_type}")
    elif a.data != b.data:
        if a.media_type != "application/json":
            out.append(f"attachment {a.name} differs")
            return
        try:
            ja, jb = json.loads(a.data), json.loads(b.data)
        except ValueError:
            out.append(f"attachment {a.name} differs (not valid JSON)")
            return
        _diff(ja, jb, f"attachment {a.name}", tol, out)


def compare_logs(actual: Path, expected: Path, tol: float = 1e-9) -> list[str]:
    """Differences between two logs (empty when they match): channels, every message in log
    time order (floats within `tol`), attachments, metadata; provenance timestamps ignored."""
    out: list[str] = []
    with LogReader(actual) as a, LogReader(expected) as b:
        ca = [(c.topic, c.schema, c.count) for c in a.channels()]
        cb = [(c.topic, c.schema, c.count) for c in b.channels()]
        if ca != cb:
            return [f"channels differ:\n  actual   {ca}\n  expected {cb}"]
        for i, (ma, mb) in enumerate(zip(a.messages(), b.messages())):
            where = f"message {i} ({mb.topic} @ {mb.log_time_ns})"
            if (ma.topic, ma.log_time_ns) != (mb.topic, mb.log_time_ns):
                out.append(f"{where}: actual is {ma.topic} @ {ma.log_time_ns}")
            else:
                _diff(ma.msg, mb.msg, where, tol, out)
            if len(out) > 20:
                out.append("... (more differences)")
                return out
        aa = {x.name: x for x in a.attachments()}
        ab = {x.name: x for x in b.attachments()}
        if sorted(aa) != sorted(ab):
            out.append(f"attachments {sorted(aa)} != {sorted(ab)}")
        for name in sorted(set(aa) & set(ab)):
            _diff_attachment(aa[name], ab[name], tol, out)
        pa, pb = a.provenance() or {}, b.provenance() or {}
        for key in sorted(set(pa) | set(pb)):
            if key in VOLATILE_PROVENANCE:
                continue
            va, vb = pa.get(key), pb.get(key)
            if key == "inputs":
                va = [i.get("sha256") for i in va or []]
                vb = [i.get("sha256") for i in vb or []]
            if va != vb:
                out.append(f"provenance {key}: {va!r} != {vb!r}")
    return out
