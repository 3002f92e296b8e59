"""Typer options every stage command shares, declared once."""

import typer

OUT = typer.Option(..., "-o", "--output", help="Output MCAP log.")
FORCE = typer.Option(False, "--force", help="Overwrite an existing output.")
QUIET = typer.Option(False, "--quiet", "-q", help="No progress bar.")
