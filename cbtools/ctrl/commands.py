"""The CTRL commands, each derived from its stage's config (cbtools/ctrl/config.py)."""

from __future__ import annotations

import typer

from cbtools.ctrl import config


def register(app: typer.Typer) -> None:
    config.register(app)
