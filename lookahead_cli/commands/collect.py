"""``lookahead collect``."""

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
    """Config of ``collect``."""

    sim: SimulatorChoice = Field(default_factory=SimulatorChoice, description="Simulator.")


def collect(
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, sim: SimOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Not built yet."""
    session = session_from("collect", config=config, set_=set_, run_dir=run_dir, seed=seed,
                           device=device, json_out=json_out, debug=debug, sim=sim)
    with session.guard():
        session.resolve(Config, load_plugins=False)
        raise NotYetAvailable("collect is not built yet")
