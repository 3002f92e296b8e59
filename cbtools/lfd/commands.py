"""The LfD commands on the `cbtools` app (simulation side and algorithm side)."""

from __future__ import annotations

import importlib


def register(app) -> None:
    for name in ("cbtools.lfd.commands_sim", "cbtools.lfd.commands_algo"):
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # the other half is not written yet
            if exc.name != name:
                raise
            continue
        module.register(app)
