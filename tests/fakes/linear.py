"""Test-only plugins: a simulator stepping a known linear system, and a tiny policy.

Registered as ``fakelin`` (simulator) and ``fakepol`` (policy) with the other fakes
(``tests/conftest.py``), so that ``collect`` finds them through entry points, in this
process and in spawned workers.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from pydantic import Field

from lookahead_cli.config import Options
from lookahead_cli.contracts import (
    Policy,
    PolicyPlugin,
    SimulatorPlugin,
    StepResult,
    Task,
    VectorEnv,
)
from lookahead_cli.data.synthetic import TINY_LAYOUT, LinearSystem


class FakeLinearOptions(Options):
    object: str = Field("cube", description="Object name (recorded only).")
    actuation: str = Field("full", description="Actuation (recorded only).")
    density: float = Field(1.0, gt=0, description="Density multiplier (recorded only).")
    size: float = Field(1.0, gt=0, description="Size multiplier (recorded only).")
    max_episode_steps: int = Field(30, gt=0, description="Time limit.")
    system_seed: int = Field(3, description="Seed of the system matrices.")


class FakeLinearTask(Task):
    def __init__(self) -> None:
        self.layout = TINY_LAYOUT
        self.action_size = 2
        self.goal_size = 4
        self.obs_size = TINY_LAYOUT.size + 4

    def observe(self, state, goal):
        return torch.cat([state, goal], dim=-1)

    def reward(self, state, action, next_state, goal):
        return -next_state[:, :4].pow(2).sum(-1)

    def success(self, state, goal):
        return torch.zeros(state.shape[0], dtype=torch.bool)

    def fallen(self, state):
        return state[:, 4:7].abs().max(-1).values > 3.0


class FakeLinearEnv(VectorEnv):
    def __init__(self, options: FakeLinearOptions, num_envs: int, seed: int) -> None:
        self.num_envs = num_envs
        self.task = FakeLinearTask()
        self.max_episode_steps = options.max_episode_steps
        self.control_dt = 1.0 / 60.0
        self.system = LinearSystem.random(TINY_LAYOUT, 2, seed=options.system_seed)
        self.rng = np.random.default_rng(seed)

    def _goals(self, n):
        q = self.rng.normal(size=(n, 4))
        return (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32)

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.state = self.system.initial(self.rng, self.num_envs)
        self.goal = self._goals(self.num_envs)
        self.t = np.zeros(self.num_envs, dtype=np.int64)
        self.ret = np.zeros(self.num_envs)
        return self.state.copy(), self.goal.copy()

    def step(self, action):
        nxt = self.system.step(self.state, action)
        reward = -np.square(nxt[:, :4]).sum(1).astype(np.float32)
        self.t += 1
        self.ret += reward
        terminated = np.abs(nxt[:, 4:7]).max(1) > 3.0
        truncated = (self.t >= self.max_episode_steps) & ~terminated
        done = terminated | truncated
        nan = np.full(self.num_envs, np.nan, dtype=np.float32)
        info = {"final_state": nxt.copy(), "success": np.zeros(self.num_envs, bool),
                "episode_return": np.where(done, self.ret, nan).astype(np.float32),
                "episode_length": np.where(done, self.t, nan).astype(np.float32),
                "episode_successes": np.where(done, 0.0, nan).astype(np.float32)}
        state = nxt.copy()
        if done.any():
            k = int(done.sum())
            state[done] = self.system.initial(self.rng, k)
            self.goal[done] = self._goals(k)
            self.t[done] = 0
            self.ret[done] = 0.0
        self.state = state
        return StepResult(state.copy(), self.goal.copy(), reward, terminated, truncated, info)


class FakeLinearSim(SimulatorPlugin):
    Options = FakeLinearOptions
    summary = "A known linear system (tests)."

    def make_task(self, options):
        return FakeLinearTask()

    def make_env(self, options, num_envs, seed):
        return FakeLinearEnv(options, num_envs, seed)


class FakePolicy(Policy):
    """A Gaussian policy with a fixed linear mean; the state is saved as JSON."""

    def __init__(self, obs_size: int, action_size: int, seed: int = 0) -> None:
        self.obs_size, self.action_size = obs_size, action_size
        g = torch.Generator().manual_seed(seed)
        self.weight = torch.randn(action_size, obs_size, generator=g) * 0.3
        self.std = 0.2

    def distribution_and_value(self, obs):
        mean = torch.tanh(obs @ self.weight.T)
        return torch.distributions.Normal(mean, self.std), torch.zeros(obs.shape[0])

    def act(self, obs, deterministic=False):
        dist, _ = self.distribution_and_value(obs)
        return (dist.mean if deterministic else dist.sample()).clamp(-1, 1)

    def save(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "policy.json").write_text(json.dumps({
            "obs_size": self.obs_size, "action_size": self.action_size,
            "weight": self.weight.tolist()}))


class FakePolicyOptions(Options):
    pass


class FakePolicyPlugin(PolicyPlugin):
    Options = FakePolicyOptions
    summary = "A fixed Gaussian policy (tests)."

    def train(self, env, options, ctx):
        raise NotImplementedError

    def load(self, directory, device):
        meta = json.loads((Path(directory) / "policy.json").read_text())
        policy = FakePolicy(meta["obs_size"], meta["action_size"])
        policy.weight = torch.tensor(meta["weight"])
        return policy
