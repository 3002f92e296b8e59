"""Pipelines: TOML files that chain stages (ARCHITECTURE.md §3)."""
