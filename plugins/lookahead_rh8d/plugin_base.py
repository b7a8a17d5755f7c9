"""What the two hand simulator plugins' factories share: options, task, envs, describe.

A backend's factory subclasses :class:`HandSimulator`, names its options model and
engine, and gives :meth:`HandSimulator.builder` (its picklable physics builder) plus
what only it can do (``make_oracle``, ``raw_steps_per_s``).
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

from pydantic import BaseModel, ValidationError

from lookahead_cli.config import format_validation_error
from lookahead_cli.contracts import SimulatorPlugin, VectorEnv
from lookahead_cli.errors import UserError
from lookahead_cli.task.inhand import InHandTask

from .actuation import build_task
from .options import HandOptions


class HandSimulator(SimulatorPlugin):
    """Base of the RH8DR simulator factories (``pybullet``, ``mujoco``)."""

    Options: ClassVar[type[HandOptions]]
    #: The engine's name in worker process names and messages.
    engine: ClassVar[str]
    #: ``--object``, ``--actuation``, ``--density`` and ``--size`` on the commands.
    shortcuts: ClassVar[tuple[str, ...]] = ("object", "actuation", "density", "size")

    def coerce(self, options: Any) -> Any:
        """``options`` as this backend's options model (from it, another model or a dict).

        Raises:
            UserError: options that fail validation.
        """
        if isinstance(options, self.Options):
            return options
        if isinstance(options, BaseModel):
            options = options.model_dump()
        try:
            return self.Options.model_validate(options or {})
        except ValidationError as exc:
            raise UserError(format_validation_error(exc, prefix="sim.options")) from exc

    @abc.abstractmethod
    def builder(self, options: Any) -> Any:
        """The picklable builder of this backend's copies (workers call it)."""

    def make_task(self, options: BaseModel) -> InHandTask:
        """The in-hand task of ``options`` (the engine is not started)."""
        return build_task(self.coerce(options))

    def make_env(self, options: BaseModel, num_envs: int, seed: int) -> VectorEnv:
        """``num_envs`` environments over ``options.num_workers`` processes."""
        from .vector_env import HandVectorEnv

        opts = self.coerce(options)
        if num_envs < 1:
            raise UserError(f"num_envs must be at least 1, got {num_envs}")
        return HandVectorEnv(self.builder(opts), num_envs, seed, self.engine)

    def make_gym_env(self, options: BaseModel | None = None,
                     render_mode: str | None = None) -> Any:
        """One environment as a ``gymnasium.Env`` (observations from ``task.observe``)."""
        from .gym_env import InHandEnv

        return InHandEnv(self.builder(self.coerce(options)), render_mode=render_mode)

    def describe(self, options: BaseModel) -> dict[str, Any]:
        """Object, actuation, density and size multipliers."""
        opts = self.coerce(options)
        return {"object": opts.object, "actuation": opts.actuation, "density": opts.density,
                "size": opts.size}
