"""The CTRL stages (issue 13): thin adapters in three modules; heavy imports inside the functions."""

from cbtools.ctrl import stages_data, stages_model, stages_policy  # noqa: F401
