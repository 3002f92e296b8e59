"""Skill reproduction and refinement (stages reproduce and refine, §3.5.2-3.5.3): Algorithm 1
in the GC with Algorithm 2's orientation constraint and Algorithm 3's adaptation to a new
start and target (`reproduce`), and Algorithm 4's human-in-the-loop refinement with Eq 3.20
(`refine`).
"""
