"""The ``mujoco`` simulator plugin: the RH8DR hand and its objects in MuJoCo."""

from __future__ import annotations

from typing import Any, ClassVar

from lookahead_rh8d.actuation import build_task
from pydantic import BaseModel, ValidationError

from lookahead_cli.config import format_validation_error
from lookahead_cli.contracts import SimulatorPlugin, VectorEnv
from lookahead_cli.errors import UserError
from lookahead_cli.task.inhand import InHandTask

from .options import MuJoCoOptions


def coerce_options(options: Any) -> MuJoCoOptions:
    """``options`` as :class:`MuJoCoOptions` (from the model, another model or a dict).

    Raises:
        UserError: options that fail validation.
    """
    if isinstance(options, MuJoCoOptions):
        return options
    if isinstance(options, BaseModel):
        options = options.model_dump()
    try:
        return MuJoCoOptions.model_validate(options or {})
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, prefix="sim.options")) from exc


class MuJoCoSimulator(SimulatorPlugin):
    """Factory of the MuJoCo in-hand environments (entry point ``mujoco``)."""

    Options: ClassVar[type[BaseModel]] = MuJoCoOptions
    summary: ClassVar[str] = (
        "RH8DR hand in MuJoCo, the same task as pybullet (same state layout, rewards and "
        "episode rules; full or tendon-driven actuation), several times faster per core"
    )

    def make_task(self, options: BaseModel) -> InHandTask:
        """The in-hand task of ``options`` (MuJoCo is not started)."""
        return build_task(coerce_options(options))

    def make_env(self, options: BaseModel, num_envs: int, seed: int) -> VectorEnv:
        """``num_envs`` environments over ``options.num_workers`` processes."""
        from lookahead_rh8d.vector_env import HandVectorEnv

        from .physics import MuJoCoBuilder

        opts = coerce_options(options)
        if num_envs < 1:
            raise UserError(f"num_envs must be at least 1, got {num_envs}")
        return HandVectorEnv(MuJoCoBuilder(opts), num_envs, seed, "MuJoCo")

    def make_gym_env(self, options: BaseModel | None = None,
                     render_mode: str | None = None) -> Any:
        """One environment as a ``gymnasium.Env`` (observations from ``task.observe``)."""
        from lookahead_rh8d.gym_env import InHandEnv

        from .physics import MuJoCoBuilder

        return InHandEnv(MuJoCoBuilder(coerce_options(options)), render_mode=render_mode)

    def make_oracle(self, options: BaseModel) -> Any:
        """The simulator as a transition function (:class:`~.oracle.MuJoCoOracle`)."""
        from .oracle import MuJoCoOracle

        return MuJoCoOracle(coerce_options(options))

    def raw_steps_per_s(self, options: BaseModel, num_envs: int, actions: Any,
                        clock: Any = None) -> float:
        """Control steps per second of a plain MuJoCo loop on the same model and calls
        as the environment (``benchmark sim``'s baseline); see :mod:`.bench`."""
        import time

        from .bench import raw_steps_per_s

        return raw_steps_per_s(coerce_options(options), num_envs, actions,
                               clock or time.perf_counter)

    def describe(self, options: BaseModel) -> dict[str, Any]:
        """Object, actuation, density and size multipliers."""
        opts = coerce_options(options)
        return {"object": opts.object, "actuation": opts.actuation, "density": opts.density,
                "size": opts.size}
