"""A tiny analytic "point" world whose physics depends on density, size and object.

A point in the plane must reach goal points. One control step moves it by
``step * action`` with ``step = STEP * OBJECT_SCALE[object] / sqrt(density) * size``:
heavier objects move less, so a policy and a model fitted to the nominal object are
wrong elsewhere, as in the paper's sweeps. Reward ``-|pos' - goal|^2``; success within
``TOL`` (a new goal follows); the episode ends past ``|pos| > FALL`` or at the time limit.

Registered as plugins ``sweep-point`` (simulator), ``sweep-policy`` and ``sweep-model``
through a test-only distribution (see ``conftest.py``), so that pool workers and Ray
tasks find them the way they find real plugins.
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

STEP, TOL, FALL = 0.5, 0.2, 3.0
OBJECT_SCALE = {"cube": 1.0, "egg": 0.7, "parallelepiped": 0.5}


def step_of(obj: str, density: float = 1.0, size: float = 1.0) -> float:
    return STEP * OBJECT_SCALE[obj] / math.sqrt(density) * size


class PointTask(Task):
    def __init__(self) -> None:
        self.layout = StateLayout((("pos", 2), ("prev_action", 2)))
        self.action_size, self.goal_size, self.obs_size = 2, 2, 6

    def observe(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return torch.cat([state, goal - state[:, :2]], dim=1)

    def reward(self, state, action, next_state, goal) -> torch.Tensor:
        return -((next_state[:, :2] - goal) ** 2).sum(dim=1)

    def success(self, state, goal) -> torch.Tensor:
        return (state[:, :2] - goal).norm(dim=1) < TOL

    def fallen(self, state) -> torch.Tensor:
        return state[:, :2].norm(dim=1) > FALL


class PointEnv(VectorEnv):
    def __init__(self, num_envs: int, step: float, max_episode_steps: int) -> None:
        self.num_envs, self.task, self.step_size = num_envs, PointTask(), step
        self.max_episode_steps, self.control_dt = max_episode_steps, 1.0 / 60.0

    def _spawn(self, i: int) -> None:
        self.pos[i] = self.rngs[i].uniform(-1.0, 1.0, 2)
        self.prev[i] = 0.0
        self.goal[i] = self.rngs[i].uniform(-1.0, 1.0, 2)
        self.t[i] = 0

    def reset(self, seed: int | None = None):
        base = 0 if seed is None else int(seed)
        self.rngs = [np.random.default_rng([base, i]) for i in range(self.num_envs)]
        self.pos = np.zeros((self.num_envs, 2))
        self.prev = np.zeros((self.num_envs, 2))
        self.goal = np.zeros((self.num_envs, 2))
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
        success = np.linalg.norm(self.pos - self.goal, axis=1) < TOL
        terminated = np.linalg.norm(self.pos, axis=1) > FALL
        truncated = (self.t >= self.max_episode_steps) & ~terminated
        final = self._state()
        for i in range(self.num_envs):
            if success[i]:
                self.goal[i] = self.rngs[i].uniform(-1.0, 1.0, 2)
            if terminated[i] or truncated[i]:
                self._spawn(i)
        return StepResult(self._state(), self.goal.astype(np.float32),
                          reward.astype(np.float32), terminated, truncated,
                          {"final_state": final, "success": success})


class PointOptions(Options):
    object: str = Field("cube", description="cube, egg or parallelepiped (step scale).")
    actuation: str = Field("full", description="Only a label.")
    density: float = Field(1.0, gt=0, description="Density multiplier.")
    size: float = Field(1.0, gt=0, description="Size multiplier.")
    max_episode_steps: int = Field(12, ge=1, description="Time limit.")
    crash_density: float | None = Field(None, description="Raise in make_env at this "
                                        "density while crash_file exists (a failing cell).")
    crash_file: str | None = Field(None, description="See crash_density.")


class SweepPointSim(SimulatorPlugin):
    Options = PointOptions
    summary = "test point world for sweeps"

    def make_task(self, options: Any) -> Task:
        return PointTask()

    def make_env(self, options: Any, num_envs: int, seed: int) -> VectorEnv:
        if (options.crash_density == options.density and options.crash_file
                and Path(options.crash_file).exists()):
            raise RuntimeError(f"simulated crash at density {options.density:g}")
        return PointEnv(num_envs, step_of(options.object, options.density, options.size),
                        options.max_episode_steps)


class LinearPolicy(Policy, torch.nn.Module):
    """Mean action ``gain * (goal - pos) / step``; fixed std; ``V = -|goal - pos|^2``."""

    def __init__(self, gain: float = 0.3, step: float = STEP, std: float = 0.5) -> None:
        torch.nn.Module.__init__(self)
        self.obs_size, self.action_size = 6, 2
        self.weight = torch.nn.Parameter(torch.tensor([gain / step]))
        self.log_std = torch.nn.Parameter(torch.full((2,), math.log(std)))

    def distribution_and_value(self, obs: torch.Tensor):
        err = obs[:, 4:]
        mean = self.weight * err
        dist = torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))
        return dist, -(err**2).sum(dim=1)

    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        with torch.no_grad():
            dist, _ = self.distribution_and_value(obs)
            return (dist.mean if deterministic else dist.sample()).clamp(-1.0, 1.0)

    def save(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        save_file({k: v.detach().contiguous() for k, v in self.state_dict().items()},
                  str(directory / "weights.safetensors"))
        (directory / "meta.json").write_text(json.dumps({"kind": "linear"}))


class PointModel(DynamicsModel):
    def __init__(self, step: float) -> None:
        self.layout, self.action_size, self.step = PointTask().layout, 2, step

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return torch.cat([state[:, :2] + self.step * action, action], dim=1)

    def save(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "meta.json").write_text(json.dumps({"step": self.step}))


class NoOptions(Options):
    pass


class SweepPolicyPlugin(PolicyPlugin):
    Options = NoOptions
    summary = "test linear policy"

    def train(self, env, options, ctx):  # pragma: no cover - not used
        raise NotImplementedError

    def load(self, directory: Path, device: torch.device) -> Policy:
        policy = LinearPolicy()
        policy.load_state_dict(load_file(str(Path(directory) / "weights.safetensors")))
        return policy.to(device)


class SweepModelPlugin(DynamicsPlugin):
    Options = NoOptions
    summary = "test exact point model"

    def create(self, layout, action_size, options, device):  # pragma: no cover
        return PointModel(STEP)

    def fit(self, model, data, options, ctx):  # pragma: no cover
        return {}

    def load(self, directory: Path, device: torch.device) -> DynamicsModel:
        return PointModel(json.loads((Path(directory) / "meta.json").read_text())["step"])


def write_artifacts(root: Path, obj: str, actuation: str = "full", gain: float = 0.25,
                    max_episode_steps: int = 12) -> tuple[Path, Path]:
    """``root/<obj>-<actuation>/{policy,dynamics}``: run directories as the real commands
    lay them out, with a policy and an exact model for the nominal ``obj``."""
    base = root / f"{obj}-{actuation}"
    policy_dir, dyn_dir = base / "policy", base / "dynamics"
    LinearPolicy(gain=gain, step=step_of(obj)).save(policy_dir / "policy")
    sim = {"name": "sweep-point", "options": {"object": obj, "actuation": actuation,
                                              "max_episode_steps": max_episode_steps}}
    (policy_dir / "config.yaml").write_text(yaml.safe_dump(
        {"seed": 0, "sim": sim, "policy": {"name": "sweep-policy", "options": {}}}))
    PointModel(step_of(obj)).save(dyn_dir / "model")
    (dyn_dir / "config.yaml").write_text(yaml.safe_dump(
        {"seed": 0, "dynamics": {"name": "sweep-model", "options": {}}}))
    return policy_dir, dyn_dir
