"""``lookahead train-policy``: the flags of :func:`lookahead_cli.stages.train.train_policy`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..stages.train import TrainPolicyConfig
from ..stages.train import train_policy as train_stage
from .common import (
    ActuationOpt,
    ConfigOpt,
    DebugOpt,
    DeviceOpt,
    JsonOpt,
    ObjectOpt,
    PolicyOpt,
    RunDirOpt,
    SeedOpt,
    SetOpt,
    SimOpt,
    session_from,
)
from .options import field_option, flags

StepsOpt = field_option(TrainPolicyConfig, "steps", "--steps")
NumEnvsOpt = field_option(TrainPolicyConfig, "num_envs", "--num-envs")
ResumeOpt = Annotated[Optional[Path], typer.Option(
    "--resume", help="Continue this run directory from its last checkpoint.",
    show_default=False)]


def train_policy(
    object: ObjectOpt = None,
    actuation: ActuationOpt = None,
    steps: StepsOpt = None,
    num_envs: NumEnvsOpt = None,
    resume: ResumeOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, sim: SimOpt = None,
    policy: PolicyOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Train a PPO policy and value function (e.g. on the RH8DR hand and a cube).

    --resume RUN_DIR continues a run from its last checkpoint with the run's own config;
    only --steps, the device, threads and transition settings may change.
    """
    session = session_from("train-policy", config=config, set_=set_, run_dir=run_dir,
                           seed=seed, device=device, json_out=json_out, debug=debug,
                           sim=sim, policy=policy)
    with session.guard():
        layers = session.layers(flags({"object": object, "actuation": actuation,
                                       "steps": steps, "num_envs": num_envs}))
        session.show(train_stage(layers, run_dir=run_dir, resume=resume))
