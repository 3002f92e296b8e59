"""Learning from demonstration (Ch. 3): the ceiling-tile cell, GC / GCO / GCOT, refinement.

Methods (subpackages, each with config.py and stages.py): `demos` (collect-demos, the scripted
expert), `align` (align), `gc` (gc), `reproduce` (reproduce, refine), `execution` (ik,
evaluate) and `experiment` (lfd-experiment and its report, Tables 3.3-3.5). Shared: `names`
(topics and types), `checks` (what the stages accept), `quat`; `commands` registers the CLI.
"""
