"""Every command's parameters (flags, defaults, kinds) as plain data, for before/after checks."""

from __future__ import annotations

import json


def _plain(value):
    if callable(value):
        return "<callable>"
    try:
        json.dumps(value)
        return value
    except TypeError:
        return str(value)


def snapshot() -> dict[str, list[dict]]:
    import typer

    from cbtools.cli import app

    def walk(cmd, prefix):
        out = {}
        subs = getattr(cmd, "commands", None)
        if subs:
            for name, sub in subs.items():
                out.update(walk(sub, prefix + [name]))
            return out
        params = []
        for p in cmd.params:
            params.append({
                "name": p.name, "kind": "option" if hasattr(p, "is_flag") else "argument",
                "opts": sorted(p.opts), "secondary": sorted(p.secondary_opts),
                "default": _plain(p.default), "required": p.required,
                "multiple": bool(p.multiple), "nargs": p.nargs,
                "is_flag": bool(getattr(p, "is_flag", False)),
            })
        out[" ".join(prefix)] = params
        return out

    return walk(typer.main.get_command(app), [])


if __name__ == "__main__":
    import sys

    snap = snapshot()
    with open(sys.argv[1], "w") as f:
        json.dump(snap, f, indent=1, sort_keys=True)
