"""The learner (stages train-policy and run-ctrl, §3.4.4-3.4.5, §3.6.2-3.6.3): the tile
environment (`env`), the translated reward of Eq 3.8-3.10 (`reward`), TRPO and the policy
network (`policy`); run-ctrl executes and scores the policy like the other methods
(cbtools.lfd.execution).
"""
