"""Shape checks at the plugin boundary.

A plugin that returns arrays of the wrong shape must fail with one line that names the
plugin, not with a broadcasting error three calls later. The core wraps what plugins
build with these checks (:func:`checked_env`, :func:`checked_policy`,
:func:`checked_dynamics`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from .contracts import DynamicsModel, Policy, StepResult, VectorEnv
from .errors import UserError


def check_shape(label: str, what: str, value: Any, shape: tuple[int, ...]) -> None:
    """Raise a one-line :class:`UserError` naming ``label`` if ``value``'s shape differs."""
    got = tuple(getattr(value, "shape", ()))
    if got != tuple(shape):
        raise UserError(f"{label} returned {what} of shape {list(got)}, expected {list(shape)}")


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

    def _check_state_goal(self, state: np.ndarray, goal: np.ndarray, where: str) -> None:
        n, task = self.num_envs, self.task
        check_shape(self.label, f"{where} state", state, (n, task.layout.size))
        check_shape(self.label, f"{where} goal", goal, (n, task.goal_size))

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        state, goal = self.inner.reset(seed=seed)
        self._check_state_goal(state, goal, "reset()")
        return state, goal

    def step(self, action: np.ndarray) -> StepResult:
        check_shape("the caller", "an action", action, (self.num_envs, self.task.action_size))
        res = self.inner.step(action)
        self._check_state_goal(res.state, res.goal, "step()")
        for name in ("reward", "terminated", "truncated"):
            check_shape(self.label, f"step() {name}", getattr(res, name), (self.num_envs,))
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
        return groups

    def step_async(self, group: int, action: np.ndarray) -> None:
        check_shape("the caller", f"group {group}'s action", action,
                    (self._group_sizes[group], self.task.action_size))
        self.inner.step_async(group, action)

    def step_wait(self, group: int) -> StepResult:
        res = self.inner.step_wait(group)
        n = self._group_sizes[group]
        check_shape(self.label, "step_wait() state", res.state, (n, self.task.layout.size))
        check_shape(self.label, "step_wait() goal", res.goal, (n, self.task.goal_size))
        for name in ("reward", "terminated", "truncated"):
            check_shape(self.label, f"step_wait() {name}", getattr(res, name), (n,))
        return res

    def render(self, index: int = 0, width: int = 320, height: int = 240) -> np.ndarray:
        return self.inner.render(index, width, height)

    def close(self) -> None:
        self.inner.close()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def checked_env(env: VectorEnv, label: str) -> VectorEnv:
    """Wrap ``env`` so that wrongly shaped results fail with a line naming ``label``."""
    return env if isinstance(env, CheckedEnv) else CheckedEnv(env, label)


def label_of(factory: Any) -> str:
    """How errors name a plugin: its entry point and distribution when the registry
    loaded it, else its class."""
    return getattr(factory, "plugin_label", None) or f"plugin {type(factory).__name__}"


def make_env(factory: Any, options: Any, num_envs: int, seed: int) -> VectorEnv:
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
        out = self.inner.act(obs, deterministic)
        check_shape(self.label, "act() actions", out, (obs.shape[0], self.action_size))
        return out

    def distribution_and_value(self, obs: torch.Tensor) -> tuple[Any, torch.Tensor]:
        dist, value = self.inner.distribution_and_value(obs)
        check_shape(self.label, "distribution_and_value() value", value, (obs.shape[0],))
        mean = getattr(dist, "mean", None)
        if mean is not None:
            check_shape(self.label, "distribution_and_value() mean", mean,
                        (obs.shape[0], self.action_size))
        return dist, value

    def save(self, directory: Any) -> None:
        self.inner.save(directory)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def checked_policy(policy: Policy, label: str) -> Policy:
    return policy if isinstance(policy, CheckedPolicy) else CheckedPolicy(policy, label)


class CheckedDynamics(DynamicsModel):
    """A :class:`DynamicsModel` whose predictions are shape-checked."""

    def __init__(self, model: DynamicsModel, label: str) -> None:
        self.inner = model
        self.label = label
        self.layout = model.layout
        self.action_size = model.action_size

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        out = self.inner.predict(state, action)
        check_shape(self.label, "predict() next states", out, tuple(state.shape))
        return out

    def save(self, directory: Any) -> None:
        self.inner.save(directory)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def checked_dynamics(model: DynamicsModel, label: str) -> DynamicsModel:
    return model if isinstance(model, CheckedDynamics) else CheckedDynamics(model, label)
