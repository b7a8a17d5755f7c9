"""Shape checks at the plugin boundary.

A plugin that returns arrays of the wrong shape must fail with one line that names the
plugin, not with a broadcasting error three calls later. The core wraps what plugins
build with these checks (:func:`checked_env`, :func:`checked_policy`,
:func:`checked_dynamics`).

A wrapper offers its contract and nothing more, plus each optional capability of
:mod:`.contracts` that the wrapped object has: :func:`checked_env` and the others build
the wrapper from its base class and one forwarding mixin per capability found (with
``isinstance``), so that ``isinstance(wrapper, Capability)`` answers as the plugin's own
object would and an undeclared attribute is an ``AttributeError``.

An exception raised inside the wrapped plugin's ``reset``, ``step``, ``act``,
``distribution_and_value``, ``predict`` or ``plan`` becomes a :class:`~.errors.PluginError`: one
line naming the plugin (entry point and distribution) and the exception, chained to it.
A :class:`CheckedEnv` also refuses a task whose layout breaks a reserved name's size
(:func:`lookahead_cli.layouts.check_reserved`).
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from pydantic import BaseModel

from .contracts import (
    CurriculumEnv,
    Discounted,
    DynamicsModel,
    OnDevice,
    ParameterCount,
    Planner,
    PluginFactory,
    Policy,
    SimulatorPlugin,
    StartStateEnv,
    StepResult,
    TrainingOutcome,
    VectorEnv,
    WorkerProcesses,
)
from .errors import PluginError, UserError
from .layouts import check_reserved

if TYPE_CHECKING:
    from .task.curriculum import GoalCurriculumOptions
    from .task.demo_starts import DemoStartOptions, TeacherStarts


def check_shape(label: str, what: str, value: Any, shape: tuple[int, ...]) -> None:
    """Raise a one-line :class:`UserError` naming ``label`` if ``value``'s shape differs."""
    got = tuple(getattr(value, "shape", ()))
    if got != tuple(shape):
        raise UserError(f"{label} returned {what} of shape {list(got)}, expected {list(shape)}")


def call(label: str, what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``; an exception other than a :class:`UserError` becomes a
    :class:`PluginError` naming ``label`` and ``what`` (the method called)."""
    try:
        return fn(*args, **kwargs)
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001 - any fault inside a plugin becomes one line
        raise PluginError(f"{label} raised in {what}: {type(exc).__name__}: {exc}") from exc


class CheckedEnv(VectorEnv):
    """A :class:`VectorEnv` whose reset and step results are shape-checked."""

    def __init__(self, env: VectorEnv, label: str) -> None:
        self.inner = env
        self.label = label
        self.num_envs = env.num_envs
        self.task = env.task
        self.max_episode_steps = env.max_episode_steps
        self.control_dt = env.control_dt
        self._group_sizes: list[int] = [env.num_envs]
        check_reserved(self.task.layout, self.task.action_size, label)

    def _check_state_goal(self, state: np.ndarray, goal: np.ndarray, where: str) -> None:
        n, task = self.num_envs, self.task
        check_shape(self.label, f"{where} state", state, (n, task.layout.size))
        check_shape(self.label, f"{where} goal", goal, (n, task.goal_size))

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        state, goal = call(self.label, "reset()", self.inner.reset, seed=seed)
        self._check_state_goal(state, goal, "reset()")
        return state, goal

    def step(self, action: np.ndarray) -> StepResult:
        check_shape("the caller", "an action", action, (self.num_envs, self.task.action_size))
        res = call(self.label, "step()", self.inner.step, action)
        self._check_state_goal(res.state, res.goal, "step()")
        for name, value in (("reward", res.reward), ("terminated", res.terminated),
                            ("truncated", res.truncated)):
            check_shape(self.label, f"step() {name}", value, (self.num_envs,))
        return res

    def row_groups(self, parts: int) -> list[np.ndarray]:
        groups = [np.asarray(g, dtype=np.int64) for g in self.inner.row_groups(parts)]
        rows = np.sort(np.concatenate(groups)) if groups else np.empty(0, dtype=np.int64)
        if not 1 <= len(groups) <= max(1, parts) or not np.array_equal(
                rows, np.arange(self.num_envs)):
            raise UserError(f"{self.label} returned row_groups({parts}) that are not at "
                            f"most {max(1, parts)} disjoint groups of all "
                            f"{self.num_envs} rows")
        self._group_sizes = [len(g) for g in groups]
        self._default_pending = None
        return groups

    def _default_groups(self) -> bool:
        """Whether the plugin keeps the base class's one group stepped by ``step`` (then
        this wrapper runs that default itself, through its checked :meth:`step`)."""
        cls = type(self.inner)
        return cls.step_async is VectorEnv.step_async and cls.step_wait is VectorEnv.step_wait

    def step_async(self, group: int, action: np.ndarray) -> None:
        check_shape("the caller", f"group {group}'s action", action,
                    (self._group_sizes[group], self.task.action_size))
        if self._default_groups():
            VectorEnv.step_async(self, group, action)
        else:
            call(self.label, "step_async()", self.inner.step_async, group, action)

    def step_wait(self, group: int) -> StepResult:
        if self._default_groups():
            return VectorEnv.step_wait(self, group)
        res = call(self.label, "step_wait()", self.inner.step_wait, group)
        n = self._group_sizes[group]
        check_shape(self.label, "step_wait() state", res.state, (n, self.task.layout.size))
        check_shape(self.label, "step_wait() goal", res.goal, (n, self.task.goal_size))
        for name, value in (("reward", res.reward), ("terminated", res.terminated),
                            ("truncated", res.truncated)):
            check_shape(self.label, f"step_wait() {name}", value, (n,))
        return res

    def render(self, index: int = 0, width: int = 320, height: int = 240) -> np.ndarray:
        return self.inner.render(index, width, height)

    def close(self) -> None:
        self.inner.close()


# ------------------------------------------------------------------ capability forwarding


class _ForwardCurriculum:
    """Forwards :class:`~.contracts.CurriculumEnv` to ``inner``."""

    inner: Any

    def set_curriculum(self, options: GoalCurriculumOptions) -> None:
        self.inner.set_curriculum(options)

    def curriculum_state(self) -> dict[str, Any]:
        return self.inner.curriculum_state()

    def load_curriculum_state(self, state: dict[str, Any]) -> None:
        self.inner.load_curriculum_state(state)

    def curriculum_metrics(self) -> dict[str, float]:
        return self.inner.curriculum_metrics()


class _ForwardStarts:
    """Forwards :class:`~.contracts.StartStateEnv` to ``inner``."""

    inner: Any

    def set_start_states(self, starts: TeacherStarts, options: DemoStartOptions) -> None:
        self.inner.set_start_states(starts, options)


class _ForwardWorkers:
    """Forwards :class:`~.contracts.WorkerProcesses` to ``inner``."""

    inner: Any

    @property
    def worker_pids(self) -> list[int]:
        return self.inner.worker_pids


class _ForwardOutcome:
    """Forwards :class:`~.contracts.TrainingOutcome` to ``inner``."""

    inner: Any

    @property
    def status(self) -> str | None:
        return self.inner.status

    @property
    def trained_steps(self) -> int:
        return self.inner.trained_steps


class _ForwardGamma:
    """Forwards :class:`~.contracts.Discounted` to ``inner``."""

    inner: Any

    @property
    def gamma(self) -> float:
        return self.inner.gamma


class _ForwardDevice:
    """Forwards :class:`~.contracts.OnDevice` to ``inner``."""

    inner: Any

    @property
    def device(self) -> torch.device:
        return self.inner.device


class _ForwardParameters:
    """Forwards :class:`~.contracts.ParameterCount` to ``inner``."""

    inner: Any

    def num_parameters(self) -> int:
        return self.inner.num_parameters()


#: The optional capabilities each wrapper forwards, with the mixin that forwards each.
_FORWARDS: dict[str, tuple[tuple[type, type], ...]] = {
    "CheckedEnv": ((CurriculumEnv, _ForwardCurriculum), (StartStateEnv, _ForwardStarts),
                   (WorkerProcesses, _ForwardWorkers)),
    "CheckedPolicy": ((TrainingOutcome, _ForwardOutcome), (Discounted, _ForwardGamma),
                      (OnDevice, _ForwardDevice), (ParameterCount, _ForwardParameters)),
    "CheckedDynamics": ((OnDevice, _ForwardDevice), (ParameterCount, _ForwardParameters)),
    "CheckedPlanner": ((Discounted, _ForwardGamma),),
}


@functools.cache
def _wrapper_class(base: type, mixins: tuple[type, ...]) -> type:
    """``base`` with ``mixins`` (one class per combination, importable by name so that
    a wrapper pickles)."""
    if not mixins:
        return base
    name = base.__name__ + "".join(m.__name__.replace("_Forward", "_") for m in mixins)
    cls = type(name, (*mixins, base), {"__module__": __name__, "__qualname__": name})
    setattr(sys.modules[__name__], name, cls)
    return cls


def _wrap(base: type, inner: Any, label: str) -> Any:
    mixins = tuple(mixin for proto, mixin in _FORWARDS[base.__name__]
                   if isinstance(inner, proto))
    return _wrapper_class(base, mixins)(inner, label)


def checked_env(env: VectorEnv, label: str) -> VectorEnv:
    """Wrap ``env`` so that wrongly shaped results fail with a line naming ``label``."""
    return env if isinstance(env, CheckedEnv) else _wrap(CheckedEnv, env, label)


def label_of(factory: PluginFactory) -> str:
    """How errors name a plugin: its entry point and distribution when the registry
    loaded it, else its class."""
    return factory.plugin_label or f"plugin {type(factory).__name__}"


def make_env(factory: SimulatorPlugin, options: BaseModel, num_envs: int,
             seed: int) -> VectorEnv:
    """``factory.make_env`` with its results shape-checked (the core's way to start one)."""
    return checked_env(factory.make_env(options, num_envs, seed), label_of(factory))


class CheckedPolicy(Policy):
    """A :class:`Policy` whose outputs are shape-checked."""

    def __init__(self, policy: Policy, label: str) -> None:
        self.inner = policy
        self.label = label
        self.obs_size = policy.obs_size
        self.action_size = policy.action_size

    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        out = call(self.label, "act()", self.inner.act, obs, deterministic)
        check_shape(self.label, "act() actions", out, (obs.shape[0], self.action_size))
        return out

    def distribution_and_value(
        self, obs: torch.Tensor
    ) -> tuple[torch.distributions.Distribution, torch.Tensor]:
        dist, value = call(self.label, "distribution_and_value()",
                           self.inner.distribution_and_value, obs)
        check_shape(self.label, "distribution_and_value() value", value, (obs.shape[0],))
        try:
            mean = dist.mean
        except NotImplementedError:  # a distribution without a closed-form mean
            mean = None
        if mean is not None:
            check_shape(self.label, "distribution_and_value() mean", mean,
                        (obs.shape[0], self.action_size))
        return dist, value

    def save(self, directory: Path) -> None:
        self.inner.save(directory)


def checked_policy(policy: Policy, label: str) -> Policy:
    """Wrap ``policy`` so that wrongly shaped outputs fail with a line naming ``label``."""
    return policy if isinstance(policy, CheckedPolicy) else _wrap(CheckedPolicy, policy, label)


class CheckedDynamics(DynamicsModel):
    """A :class:`DynamicsModel` whose predictions are shape-checked."""

    def __init__(self, model: DynamicsModel, label: str) -> None:
        self.inner = model
        self.label = label
        self.layout = model.layout
        self.action_size = model.action_size

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        out = call(self.label, "predict()", self.inner.predict, state, action)
        check_shape(self.label, "predict() next states", out, tuple(state.shape))
        return out

    def save(self, directory: Path) -> None:
        self.inner.save(directory)


def checked_dynamics(model: DynamicsModel, label: str) -> DynamicsModel:
    """Wrap ``model`` so that wrongly shaped predictions fail with a line naming ``label``."""
    return model if isinstance(model, CheckedDynamics) \
        else _wrap(CheckedDynamics, model, label)


class CheckedPlanner(Planner):
    """A :class:`Planner` whose actions are shape-checked and whose faults name it."""

    def __init__(self, planner: Planner, label: str) -> None:
        self.inner = planner
        self.label = label

    def plan(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        out = call(self.label, "plan()", self.inner.plan, state, goal)
        if not isinstance(out, torch.Tensor) or out.ndim != 2 or out.shape[0] != state.shape[0]:
            got = list(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
            raise UserError(f"{self.label} returned plan() actions of shape {got}, expected "
                            f"[{state.shape[0]}, action_size]")
        return out

    def reset(self) -> None:
        call(self.label, "reset()", self.inner.reset)


def checked_planner(planner: Planner, label: str) -> Planner:
    """Wrap ``planner`` so that its faults and wrongly shaped actions name ``label``."""
    return planner if isinstance(planner, CheckedPlanner) \
        else _wrap(CheckedPlanner, planner, label)
