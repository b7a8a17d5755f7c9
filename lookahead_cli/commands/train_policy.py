"""``lookahead train-policy``: the flags of :func:`lookahead_cli.stages.train.train_policy`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..stages.base import StageReport
from ..stages.train import TrainPolicyConfig, resolve
from ..stages.train import train_policy as train_stage
from .common import Session, command
from .options import FROM_SIMULATOR, as_str, field_option, flags

StepsOpt = field_option(TrainPolicyConfig, "steps", "--steps")
NumEnvsOpt = field_option(TrainPolicyConfig, "num_envs", "--num-envs")
DemosOpt = field_option(TrainPolicyConfig, "demos", "--demos")
InitFromOpt = field_option(TrainPolicyConfig, "init_from", "--init-from")
ResumeOpt = Annotated[Optional[Path], typer.Option(
    "--resume", help="Continue this run directory from its last checkpoint.",
    show_default=False)]


@command("train-policy", plugins=("sim", "policy"), shortcuts=FROM_SIMULATOR)
def train_policy(
    session: Session,
    steps: StepsOpt = None,
    num_envs: NumEnvsOpt = None,
    demos: DemosOpt = None,
    init_from: InitFromOpt = None,
    resume: ResumeOpt = None,
) -> StageReport:
    """Train a policy (and its value function) on a simulator.

    --resume RUN_DIR continues a run from its last checkpoint with the run's own config;
    only --steps, the device, threads and transition settings may change.
    --init-from RUN starts a new run from RUN's networks under this run's config
    (fine-tuning with other options, or on another simulator).
    """
    layers = session.layers(flags({"steps": steps, "num_envs": num_envs,
                                   "demos": as_str(demos),
                                   "init_from": as_str(init_from)}))
    return train_stage(resolve(layers, resume), run_dir=session.run_dir, resume=resume)
