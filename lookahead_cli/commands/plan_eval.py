"""``lookahead plan-eval``."""

from __future__ import annotations

from pydantic import Field

from ..config import CommandConfig, SimulatorChoice
from ..errors import NotYetAvailable
from .common import (
    ConfigOpt,
    DebugOpt,
    DeviceOpt,
    JsonOpt,
    RunDirOpt,
    SeedOpt,
    SetOpt,
    SimOpt,
    session_from,
)


class Config(CommandConfig):
    """Config of ``plan-eval``."""

    sim: SimulatorChoice = Field(default_factory=SimulatorChoice, description="Simulator.")


def plan_eval(
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, sim: SimOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Not built yet."""
    session = session_from("plan-eval", config=config, set_=set_, run_dir=run_dir, seed=seed,
                           device=device, json_out=json_out, debug=debug, sim=sim)
    with session.guard():
        session.resolve(Config, load_plugins=False)
        raise NotYetAvailable("plan-eval is not built yet")
