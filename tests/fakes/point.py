"""The point world: analytic stand-ins for a task, policy, dynamics model, simulator and
their plugins (registered as ``point``, ``point-policy`` and ``point-model``, see
``tests/conftest.py``).

A point ``pos`` in R^D must reach a goal position. Dynamics (both the fake simulator and
the fake model): ``pos' = pos + step * a``, ``prev_action' = a``, where ``step`` is
``STEP`` for the nominal object and shrinks with the object, its density and its size
(:func:`step_of`), so that a policy and a model fitted to one object are wrong on
another, as in the paper's sweeps. Reward ``-|pos' - goal|^2``; success within the
tolerance (then a new goal is drawn from the copy's own goal stream); the episode ends
(falls) beyond ``|pos| > FALL`` or at the time limit.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from pydantic import Field
from safetensors.torch import load_file, save_file

from lookahead_cli.config import Options
from lookahead_cli.contracts import (
    DynamicsModel,
    DynamicsPlugin,
    Policy,
    PolicyPlugin,
    SimulatorPlugin,
    StateLayout,
    StepResult,
    Task,
    VectorEnv,
)

STEP = 0.5
TOL = 0.15
FALL = 3.0
OBJECT_SCALE = {"cube": 1.0, "egg": 0.7, "parallelepiped": 0.5}


def step_of(obj: str = "cube", density: float = 1.0, size: float = 1.0) -> float:
    """The step of ``obj`` at these density and size multipliers."""
    return STEP * OBJECT_SCALE[obj] / math.sqrt(density) * size


class PointTask(Task):
    """Reach a goal point; state = [pos (D), prev_action (D)], obs = [state, goal - pos]."""

    def __init__(self, dim: int = 2, tol: float = TOL) -> None:
        self.dim, self.tol = dim, tol
        self.layout = StateLayout((("pos", dim), ("prev_action", dim)))
        self.action_size = dim
        self.goal_size = dim
        self.obs_size = 3 * dim

    def observe(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return torch.cat([state, goal - state[:, : self.dim]], dim=1)

    def reward(self, state, action, next_state, goal) -> torch.Tensor:
        return -((next_state[:, : self.dim] - goal) ** 2).sum(dim=1)

    def success(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return (state[:, : self.dim] - goal).norm(dim=1) < self.tol

    def fallen(self, state: torch.Tensor) -> torch.Tensor:
        return state[:, : self.dim].norm(dim=1) > FALL


class PointDynamics(DynamicsModel):
    """The exact model of the point task (``step`` may be set wrong on purpose)."""

    def __init__(self, dim: int = 2, step: float = STEP) -> None:
        self.layout = PointTask(dim).layout
        self.action_size = dim
        self.dim = dim
        self.step = step
        self.calls: list[tuple[int, ...]] = []

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        self.calls.append(tuple(state.shape))
        return torch.cat([state[:, : self.dim] + self.step * action, action], dim=1)

    def save(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "meta.json").write_text(json.dumps({"dim": self.dim, "step": self.step}))


class GaussianPolicy(Policy, torch.nn.Module):
    """A linear Gaussian policy with a linear value function.

    With ``gain`` the mean action is ``gain * (goal - pos) / step`` (a proportional
    controller for an object of that step); ``std`` is the fixed standard deviation;
    ``value_weight`` weighs ``V(obs) = value_weight * -|goal - pos|^2 + value_bias``.
    """

    def __init__(self, dim: int = 2, gain: float = 0.0, std: float = 2.0,
                 value_weight: float = 0.0, value_bias: float = 0.0,
                 step: float = STEP) -> None:
        torch.nn.Module.__init__(self)
        self.obs_size, self.action_size, self.dim = 3 * dim, dim, dim
        self.actor = torch.nn.Linear(3 * dim, dim)
        with torch.no_grad():
            self.actor.weight.zero_()
            self.actor.weight[:, 2 * dim:] = torch.eye(dim) * gain / step
            self.actor.bias.zero_()
        self.log_std = torch.nn.Parameter(torch.full((dim,), float(np.log(std))))
        self.value_weight, self.value_bias = value_weight, value_bias

    def _value(self, obs: torch.Tensor) -> torch.Tensor:
        err = obs[:, 2 * self.dim:]
        return self.value_weight * -(err**2).sum(dim=1) + self.value_bias

    def distribution_and_value(self, obs: torch.Tensor):
        mean = self.actor(obs)
        dist = torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))
        return dist, self._value(obs)

    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        with torch.no_grad():
            dist, _ = self.distribution_and_value(obs)
            a = dist.mean if deterministic else dist.sample()
        return a.clamp(-1.0, 1.0)

    def save(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        save_file({k: v.detach().contiguous() for k, v in self.state_dict().items()},
                  str(directory / "weights.safetensors"))
        (directory / "meta.json").write_text(json.dumps({
            "dim": self.dim, "value_weight": self.value_weight, "value_bias": self.value_bias}))

    @classmethod
    def load(cls, directory: Path) -> GaussianPolicy:
        meta = json.loads((directory / "meta.json").read_text())
        policy = cls(meta["dim"], value_weight=meta["value_weight"],
                     value_bias=meta["value_bias"])
        policy.load_state_dict(load_file(str(directory / "weights.safetensors")))
        return policy


class PointEnv(VectorEnv):
    """A vectorized point task with same-step autoreset (the simulator contract).

    Args:
        num_envs: copies.
        dim: dimension of the point.
        max_episode_steps: time limit.
        step: how far one action moves the point (:func:`step_of`).
        tol: success tolerance.
    """

    def __init__(self, num_envs: int, dim: int = 2, max_episode_steps: int = 20,
                 step: float = STEP, tol: float = TOL) -> None:
        self.num_envs, self.task = num_envs, PointTask(dim, tol)
        self.max_episode_steps, self.control_dt = max_episode_steps, 1.0 / 60.0
        self.dim, self.step_size, self.tol = dim, step, tol
        self.reset_seeds: list[int | None] = []
        self.closed = False

    def _spawn(self, i: int) -> None:
        self.pos[i] = self.rngs[i].uniform(-1.0, 1.0, self.dim)
        self.prev[i] = 0.0
        self.goal[i] = self.goal_rngs[i].uniform(-1.0, 1.0, self.dim)
        self.t[i] = 0

    def reset(self, seed: int | None = None):
        self.reset_seeds.append(seed)
        base = 0 if seed is None else seed
        self.rngs = [np.random.default_rng([base, i, 0]) for i in range(self.num_envs)]
        self.goal_rngs = [np.random.default_rng([base, i, 1]) for i in range(self.num_envs)]
        self.pos = np.zeros((self.num_envs, self.dim))
        self.prev = np.zeros((self.num_envs, self.dim))
        self.goal = np.zeros((self.num_envs, self.dim))
        self.t = np.zeros(self.num_envs, dtype=int)
        for i in range(self.num_envs):
            self._spawn(i)
        return self._state(), self.goal.astype(np.float32)

    def _state(self) -> np.ndarray:
        return np.concatenate([self.pos, self.prev], axis=1).astype(np.float32)

    def step(self, action: np.ndarray) -> StepResult:
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.pos = self.pos + self.step_size * action
        self.prev = action.copy()
        self.t += 1
        reward = -((self.pos - self.goal) ** 2).sum(axis=1)
        success = np.linalg.norm(self.pos - self.goal, axis=1) < self.tol
        terminated = np.linalg.norm(self.pos, axis=1) > FALL
        truncated = (self.t >= self.max_episode_steps) & ~terminated
        final = self._state()
        for i in range(self.num_envs):
            if success[i]:
                self.goal[i] = self.goal_rngs[i].uniform(-1.0, 1.0, self.dim)
            if terminated[i] or truncated[i]:
                self._spawn(i)
        info = {"final_state": final, "success": success}
        return StepResult(self._state(), self.goal.astype(np.float32),
                          reward.astype(np.float32), terminated, truncated, info)

    def render(self, index: int = 0, width: int = 32, height: int = 24) -> np.ndarray:
        frame = np.zeros((height, width, 3), dtype=np.uint8)
        x = int(np.clip((self.pos[index, 0] + FALL) / (2 * FALL) * (width - 1), 0, width - 1))
        frame[:, x] = 255
        return frame

    def close(self) -> None:
        self.closed = True


# --------------------------------------------------------------------------- plugins


class PointSimOptions(Options):
    object: str = Field("cube", description="cube, egg or parallelepiped (step scale).")
    actuation: str = Field("full", description="Only a label here.")
    dim: int = Field(2, description="Dimension of the point.")
    density: float = Field(1.0, gt=0, description="Density multiplier (step scale).")
    size: float = Field(1.0, gt=0, description="Size multiplier (step scale).")
    tol: float = Field(TOL, gt=0, description="Success tolerance.")
    max_episode_steps: int = Field(20, ge=1, description="Time limit.")
    crash_density: float | None = Field(None, description="Raise in make_env at this "
                                        "density while crash_file exists (a failing cell).")
    crash_file: str | None = Field(None, description="See crash_density.")


class PointSimulator(SimulatorPlugin):
    Options = PointSimOptions
    summary = "test point task"
    made: list[int] = []

    def make_task(self, options: Any) -> Task:
        return PointTask(options.dim, options.tol)

    def make_env(self, options: Any, num_envs: int, seed: int) -> VectorEnv:
        if (options.crash_density == options.density and options.crash_file
                and Path(options.crash_file).exists()):
            raise RuntimeError(f"simulated crash at density {options.density:g}")
        PointSimulator.made.append(num_envs)
        return PointEnv(num_envs, options.dim, options.max_episode_steps,
                        step_of(options.object, options.density, options.size), options.tol)


class NoOptions(Options):
    pass


class PointPolicyPlugin(PolicyPlugin):
    Options = NoOptions
    summary = "test gaussian policy"

    def train(self, env, options, ctx):  # pragma: no cover - not used
        raise NotImplementedError

    def load(self, directory: Path, device: torch.device) -> Policy:
        return GaussianPolicy.load(Path(directory)).to(device)


class PointDynamicsPlugin(DynamicsPlugin):
    Options = NoOptions
    summary = "test exact point model"

    def create(self, layout, action_size, options, device) -> DynamicsModel:
        return PointDynamics(action_size)

    def fit(self, model, data, options, ctx):  # pragma: no cover - not used
        return {}

    def load(self, directory: Path, device: torch.device) -> DynamicsModel:
        meta = json.loads((Path(directory) / "meta.json").read_text())
        return PointDynamics(meta["dim"], meta["step"])


# --------------------------------------------------------------------------- run directories


def write_policy_run(path: Path, gain: float = 0.3, std: float = 0.5,
                     sim_options: dict | None = None, step: float = STEP) -> Path:
    """A train-policy run directory holding a point policy."""
    path.mkdir(parents=True, exist_ok=True)
    GaussianPolicy(2, gain=gain, std=std, value_weight=1.0, step=step).save(path / "policy")
    cfg = {"seed": 0, "sim": {"name": "point", "options": sim_options or {}},
           "policy": {"name": "point-policy", "options": {}}}
    (path / "config.yaml").write_text(yaml.safe_dump(cfg))
    return path


def write_dynamics_run(path: Path, step: float = STEP) -> Path:
    """A fit-dynamics run directory holding the exact point model."""
    path.mkdir(parents=True, exist_ok=True)
    PointDynamics(2, step).save(path / "model")
    (path / "config.yaml").write_text(yaml.safe_dump(
        {"seed": 0, "dynamics": {"name": "point-model", "options": {}}}))
    return path


def write_artifacts(root: Path, obj: str, actuation: str = "full", gain: float = 0.25,
                    max_episode_steps: int = 12) -> tuple[Path, Path]:
    """``root/<obj>-<actuation>/{policy,dynamics}``: run directories as the real commands
    lay them out, with a policy and an exact model for the nominal ``obj`` (what the
    sweep tests evaluate; success tolerance 0.2)."""
    base = root / f"{obj}-{actuation}"
    sim = {"object": obj, "actuation": actuation, "max_episode_steps": max_episode_steps,
           "tol": 0.2}
    policy_dir = write_policy_run(base / "policy", gain=gain, std=0.5, sim_options=sim,
                                  step=step_of(obj))
    dyn_dir = write_dynamics_run(base / "dynamics", step=step_of(obj))
    return policy_dir, dyn_dir
