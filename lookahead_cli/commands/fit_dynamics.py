"""``lookahead fit-dynamics``: the flags of
:func:`lookahead_cli.stages.fit.fit_dynamics`."""

from __future__ import annotations

from typing import Annotated

import typer

from ..stages.fit import fit_dynamics as fit_stage
from .common import (
    ConfigOpt,
    DatasetOpt,
    DebugOpt,
    DeviceOpt,
    DynamicsOpt,
    JsonOpt,
    RunDirOpt,
    SeedOpt,
    SetOpt,
    session_from,
)
from .options import flags

EpochsOpt = Annotated[int | None, typer.Option(
    "--epochs", help="Maximum epochs (sets dynamics.options.max_epochs) (default: the "
    "plugin's).", show_default=False)]
ForceOpt = Annotated[bool, typer.Option("--force", help="Write into a non-empty --run-dir.")]


def fit_dynamics(
    dataset: DatasetOpt = None,
    epochs: EpochsOpt = None,
    force: ForceOpt = False,
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, dynamics: DynamicsOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Fit a dynamics model (mlp or modular) on a transition dataset; report its errors.

    Early stopping on the validation loss; the report is the paper's table (RMSE on the
    train and test sets, MAE per component on the test set) plus open-loop errors after
    1, 2, 5 and 20 steps on held-out episodes, and a plot of predicted against true
    trajectories.
    """
    session = session_from("fit-dynamics", config=config, set_=set_, run_dir=run_dir,
                           seed=seed, device=device, json_out=json_out, debug=debug,
                           dynamics=dynamics)
    with session.guard():
        layers = session.layers(flags({
            "dataset": str(dataset) if dataset is not None else None, "epochs": epochs}))
        session.show(fit_stage(layers, run_dir, force))
