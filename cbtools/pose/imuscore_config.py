"""Configs and commands of the imuscore estimator stages (issue 12); light: no torch at import."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add this part's stage commands to the cbtools app."""
