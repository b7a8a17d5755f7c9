"""The ``mujoco`` simulator plugin: the RH8DR hand and its objects in MuJoCo."""

from __future__ import annotations

from typing import Any, ClassVar

from lookahead_rh8d.plugin_base import HandSimulator
from pydantic import BaseModel

from .options import MuJoCoOptions


class MuJoCoSimulator(HandSimulator):
    """Factory of the MuJoCo in-hand environments (entry point ``mujoco``)."""

    Options: ClassVar[type[BaseModel]] = MuJoCoOptions
    engine: ClassVar[str] = "MuJoCo"
    summary: ClassVar[str] = (
        "RH8DR hand in MuJoCo, the same task as pybullet (same state layout, rewards and "
        "episode rules; full or tendon-driven actuation), several times faster per core"
    )

    def builder(self, options: Any) -> Any:
        """MuJoCo copies for these options (:class:`~.physics.MuJoCoBuilder`)."""
        from .physics import MuJoCoBuilder

        return MuJoCoBuilder(options)

    def make_oracle(self, options: BaseModel) -> Any:
        """The simulator as a transition function (:class:`~.oracle.MuJoCoOracle`)."""
        from .oracle import MuJoCoOracle

        return MuJoCoOracle(self.coerce(options))

    def raw_steps_per_s(self, options: BaseModel, num_envs: int, actions: Any,
                        clock: Any = None) -> float:
        """Control steps per second of a plain MuJoCo loop on the same model and calls
        as the environment (``benchmark sim``'s baseline); see :mod:`.bench`."""
        import time

        from .bench import raw_steps_per_s

        return raw_steps_per_s(self.coerce(options), num_envs, actions,
                               clock or time.perf_counter)
