"""lfd-experiment's config: a frozen dataclass, its fields the stage's parameters.

Field name = pipeline key = CLI flag; annotation = type; default = default; the string under a
field = its help (cbtools/cli_stage.py derives the command from it). The protocol's own fields
(`ExperimentConfig`) and their help are in cbtools/lfd/experiment/experiment.py.
Only numpy and light cbtools modules are imported here, so building the CLI stays instant.
"""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.lfd import checks as K
from cbtools.lfd.experiment.experiment import ExperimentConfig
from cbtools.params import param
from cbtools.pipeline import executors as X


@dataclass(frozen=True)
class ExperimentStageConfig(ExperimentConfig):
    min_success: float = -1.0
    """Fail (exit 1) when the GCO or the phase-2 success rate (GCOT + refinement with --refine,
    else GCOT) is below this percentage; < 0: no check."""
    save_paths: int = 2
    """Tile paths of the first trials of each method written to the log (for the view)."""
    executor: str = param("local", choices=X.EXECUTORS, help=X.EXECUTOR_HELP)
    ray_address: str = param("", help=X.ADDRESS_HELP)

    def redacted(self, params: dict) -> dict:
        return X.without_placement(params)   # where it ran changes no result

    def __post_init__(self):
        super().__post_init__()
        X.check_placement(self.executor, self.ray_address)
        K.min_success(self.min_success)
        K.number("save_paths", self.save_paths, 0, K.MAX_STARTS, integer=True, why="MAX_STARTS")
