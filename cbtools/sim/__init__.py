"""Simulated worlds shared by the domains: robot descriptions, the ceiling-tile cell, rigs.

Modules here import pybullet/torch only inside functions, so importing them is cheap.
"""
