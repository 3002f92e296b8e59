"""Rerun views of cbtools logs (ARCHITECTURE.md §4)."""
