"""``lookahead train-policy``: train a policy and value function on a simulator."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from pydantic import Field

from ..config import CommandConfig, PolicyChoice, SimulatorChoice
from ..errors import NotYetAvailable
from .common import (
    ConfigOpt,
    DebugOpt,
    DeviceOpt,
    JsonOpt,
    PolicyOpt,
    RunDirOpt,
    SeedOpt,
    SetOpt,
    SimOpt,
    session_from,
)


class TrainPolicyConfig(CommandConfig):
    """Config of ``train-policy``."""

    sim: SimulatorChoice = Field(default_factory=SimulatorChoice, description="Simulator.")
    policy: PolicyChoice = Field(default_factory=PolicyChoice, description="Policy plugin.")
    num_envs: int = Field(16, gt=0, description="Environment copies stepped together.")
    steps: int = Field(2_000_000, gt=0, description="Environment steps to train for, "
                       "summed over copies.")
    keep_transitions: bool = Field(True, description="Write the training transitions to "
                                   "transitions.h5 in the run directory for fit-dynamics.")


def train_policy(
    object: Annotated[Optional[str], typer.Option("--object", help="Object: cube, egg or "
                      "parallelepiped (sets sim.options.object).", show_default=False)] = None,
    actuation: Annotated[Optional[str], typer.Option("--actuation", help="full or under "
                         "(sets sim.options.actuation).", show_default=False)] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", help="Environment steps to "
                     "train for [default: 2000000].", show_default=False)] = None,
    num_envs: Annotated[Optional[int], typer.Option("--num-envs", help="Environment copies "
                        "[default: 16].", show_default=False)] = None,
    resume: Annotated[Optional[Path], typer.Option("--resume", help="Continue this run "
                      "directory from its last checkpoint.", show_default=False)] = None,
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, sim: SimOpt = None,
    policy: PolicyOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Train a PPO policy and value function (e.g. on the RH8DR hand and a cube)."""
    session = session_from("train-policy", config=config, set_=set_, run_dir=run_dir,
                           seed=seed, device=device, json_out=json_out, debug=debug,
                           sim=sim, policy=policy)
    with session.guard():
        session.resolve(TrainPolicyConfig, flags={
            "sim.options.object": object, "sim.options.actuation": actuation,
            "steps": steps, "num_envs": num_envs})
        raise NotYetAvailable("train-policy: the training loop is not built yet")
