"""``lookahead fit-dynamics``: the flags of
:func:`lookahead_cli.stages.fit.fit_dynamics`."""

from __future__ import annotations

from typing import Annotated

import typer

from ..stages.base import StageReport
from ..stages.fit import fit_dynamics as fit_stage
from ..stages.fit import resolve
from .common import (
    DatasetOpt,
    Session,
    command,
)
from .options import as_str, flags

EpochsOpt = Annotated[int | None, typer.Option(
    "--epochs", help="Maximum epochs (sets dynamics.options.max_epochs) (default: the "
    "plugin's).", show_default=False)]
ForceOpt = Annotated[bool, typer.Option("--force", help="Write into a non-empty --run-dir.")]


@command("fit-dynamics", plugins=("dynamics",))
def fit_dynamics(
    session: Session,
    dataset: DatasetOpt = None,
    epochs: EpochsOpt = None,
    force: ForceOpt = False,
) -> StageReport:
    """Fit a dynamics model (mlp or modular) on a transition dataset; report its errors.

    Early stopping on the validation loss; the report is the paper's table (RMSE on the
    train and test sets, MAE per component on the test set) plus open-loop errors after
    1, 2, 5 and 20 steps on held-out episodes, and a plot of predicted against true
    trajectories.
    """
    cfg = resolve(session.layers(flags({"dataset": as_str(dataset), "epochs": epochs})))
    return fit_stage(cfg, session.run_dir, force)
