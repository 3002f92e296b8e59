"""Demonstrations (stage collect-demos; the demonstrations of the §3.6.1 protocol): a scripted
expert with human variability carries the tile into a target cell of the simulated ceiling
(`expert`, also Algorithm 4's "human" for refine and lfd-experiment, and the videos of CTRL);
`logio` is the demonstrations' PoseStamped log IO that align, gc, refine, ik, lfd-experiment
and CTRL read them with.
"""
