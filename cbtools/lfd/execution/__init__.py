"""Execution and scoring (stages ik and evaluate, §3.6.3): the batched IK on the project's
URDFs (`ik`), the joint trajectories executed in pybullet and each installation trial scored
(`evaluate`); `logio` writes the TrialResult / TrialSummary messages (evaluate,
lfd-experiment; run-ctrl writes the same fields).
"""
