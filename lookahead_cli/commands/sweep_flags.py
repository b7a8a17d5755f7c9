"""The flags both sweep commands share, made from the config fields they set; ``command(...,
sweep=True)`` adds the ``sweep`` section's."""

from __future__ import annotations

from ..sweeps.cost import CostConfig
from ..sweeps.options import GRID_HELP
from ..sweeps.sources import EvalSweepConfig
from .options import field_option

ExecutorOpt = field_option(EvalSweepConfig, "sweep.executor", "--executor")
WorkersOpt = field_option(EvalSweepConfig, "sweep.workers", "--workers")
AddressOpt = field_option(EvalSweepConfig, "sweep.address", "--address")
RetriesOpt = field_option(EvalSweepConfig, "sweep.retries", "--retries")

HorizonGridOpt = field_option(CostConfig, "horizon", "--horizon", kind=str, note=GRID_HELP)
TrajectoriesGridOpt = field_option(CostConfig, "trajectories", "--trajectories", kind=str,
                                   note=GRID_HELP)
ElitesGridOpt = field_option(CostConfig, "elites", "--elites", kind=str, note=GRID_HELP)
TimingStepsOpt = field_option(CostConfig, "timing_steps", "--timing-steps")


#: The sweep section's flags by their parameter name (each sets ``sweep.<name>``).
SWEEP_OPTIONS = {"executor": ExecutorOpt, "workers": WorkersOpt, "address": AddressOpt,
                 "retries": RetriesOpt}
