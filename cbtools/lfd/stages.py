"""The LfD stages: the simulated cell's (collect-demos, ik, evaluate, lfd-experiment) and the
algorithms' (align, gc, reproduce, refine)."""

from cbtools.lfd import stages_sim  # noqa: F401

try:
    from cbtools.lfd import stages_algo  # noqa: F401
except ModuleNotFoundError as exc:  # the algorithm stages are not written yet
    if exc.name != "cbtools.lfd.stages_algo":
        raise
