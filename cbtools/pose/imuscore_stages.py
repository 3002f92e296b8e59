"""The imuscore estimator stages (issue 12): thin adapters; heavy imports inside the functions."""

from __future__ import annotations
