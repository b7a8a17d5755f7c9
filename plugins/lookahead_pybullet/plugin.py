"""The ``pybullet`` simulator plugin: the RH8DR hand and its objects in PyBullet."""

from __future__ import annotations

from typing import Any, ClassVar

from lookahead_rh8d.actuation import build_task
from pydantic import BaseModel, ValidationError

from lookahead_cli.config import format_validation_error
from lookahead_cli.contracts import SimulatorPlugin, VectorEnv
from lookahead_cli.errors import UserError
from lookahead_cli.task.inhand import InHandTask

from .options import PyBulletOptions


def coerce_options(options: Any) -> PyBulletOptions:
    """``options`` as :class:`PyBulletOptions` (from the model, another model or a dict).

    Raises:
        UserError: options that fail validation.
    """
    if isinstance(options, PyBulletOptions):
        return options
    if isinstance(options, BaseModel):
        options = options.model_dump()
    try:
        return PyBulletOptions.model_validate(options or {})
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, prefix="sim.options")) from exc


def _builder(opts: PyBulletOptions) -> Any:
    """The picklable builder of PyBullet copies for these options."""
    from lookahead_rh8d import rh8d

    from . import objects
    from .hand import PyBulletBuilder

    asset = objects.build(opts.object, opts.density, opts.size)
    return PyBulletBuilder(opts, rh8d.hand_urdf_path(), asset)


class PyBulletSimulator(SimulatorPlugin):
    """Factory of the PyBullet in-hand environments (entry point ``pybullet``)."""

    Options: ClassVar[type[BaseModel]] = PyBulletOptions
    summary: ClassVar[str] = (
        "RH8DR hand in PyBullet rotating a cube, egg or parallelepiped on its palm to goal "
        "orientations (17 joints, full or tendon-driven actuation)"
    )

    def make_task(self, options: BaseModel) -> InHandTask:
        """The in-hand task of ``options`` (PyBullet is not started)."""
        return build_task(coerce_options(options))

    def make_oracle(self, options: BaseModel) -> Any:
        """The simulator as a transition function (:class:`~.oracle.PyBulletOracle`)."""
        from .oracle import PyBulletOracle

        return PyBulletOracle(coerce_options(options))

    def make_env(self, options: BaseModel, num_envs: int, seed: int) -> VectorEnv:
        """``num_envs`` environments over ``options.num_workers`` processes."""
        from lookahead_rh8d.vector_env import HandVectorEnv

        opts = coerce_options(options)
        if num_envs < 1:
            raise UserError(f"num_envs must be at least 1, got {num_envs}")
        return HandVectorEnv(_builder(opts), num_envs, seed, "PyBullet")

    def make_gym_env(self, options: BaseModel | None = None,
                     render_mode: str | None = None) -> Any:
        """One environment as a ``gymnasium.Env`` (observations from ``task.observe``)."""
        from lookahead_rh8d.gym_env import InHandEnv

        return InHandEnv(_builder(coerce_options(options)), render_mode=render_mode)

    def raw_steps_per_s(self, options: BaseModel, num_envs: int, actions: Any,
                        clock: Any = None) -> float:
        """Control steps per second of a plain PyBullet loop on the same clients and
        calls as the environment (``benchmark sim``'s baseline); see :mod:`.bench`.
        ``clock`` is ``time.perf_counter`` (default) or ``time.process_time``."""
        import time

        from .bench import raw_steps_per_s

        return raw_steps_per_s(coerce_options(options), num_envs, actions,
                               clock or time.perf_counter)

    def describe(self, options: BaseModel) -> dict[str, Any]:
        """Object, actuation, density and size multipliers."""
        opts = coerce_options(options)
        return {"object": opts.object, "actuation": opts.actuation, "density": opts.density,
                "size": opts.size}
