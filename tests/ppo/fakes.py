"""A small fake vector environment (point mass reaching a goal) for runner tests."""

from __future__ import annotations

import numpy as np
import torch

from lookahead_cli.contracts import StateLayout, StepResult, Task, VectorEnv


class PointTask(Task):
    """A 2-D point that should reach a goal; falls when it leaves the unit box x 2."""

    def __init__(self) -> None:
        self.layout = StateLayout((("pos", 2), ("vel", 2)))
        self.action_size = 2
        self.goal_size = 2
        self.obs_size = 6

    def observe(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return torch.cat([state, goal - state[:, :2]], dim=-1)

    def reward(self, state, action, next_state, goal):
        return -torch.linalg.norm(next_state[:, :2] - goal, dim=-1)

    def success(self, state, goal):
        return torch.linalg.norm(state[:, :2] - goal, dim=-1) < 0.1

    def fallen(self, state):
        return state[:, :2].abs().max(dim=-1).values > 2.0


class PointEnv(VectorEnv):
    """Same-step autoreset, a time limit, falls, and info episode statistics.

    Args:
        num_envs: copies.
        max_episode_steps: time limit.
        nan_after: report NaN rewards from this many steps on (to test divergence).
    """

    def __init__(self, num_envs: int = 4, max_episode_steps: int = 10,
                 nan_after: int | None = None) -> None:
        self.num_envs = num_envs
        self.task = PointTask()
        self.max_episode_steps = max_episode_steps
        self.control_dt = 0.1
        self.nan_after = nan_after
        self.steps = 0
        self.rng = np.random.default_rng(0)
        self.closed = False

    def _new(self, idx: np.ndarray) -> None:
        k = len(idx)
        self.state[idx] = 0.0
        self.state[idx, :2] = self.rng.uniform(-0.5, 0.5, size=(k, 2))
        self.goal[idx] = self.rng.uniform(-1, 1, size=(k, 2))
        self.t[idx] = 0
        self.ret[idx] = 0.0

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)
        n = self.num_envs
        self.state = np.zeros((n, 4), dtype=np.float32)
        self.goal = np.zeros((n, 2), dtype=np.float32)
        self.t = np.zeros(n, dtype=np.int64)
        self.ret = np.zeros(n, dtype=np.float64)
        self._new(np.arange(n))
        return self.state.copy(), self.goal.copy()

    def step(self, action):
        action = np.asarray(action, dtype=np.float32)
        prev = self.state.copy()
        nxt = prev.copy()
        nxt[:, 2:] = action
        nxt[:, :2] = prev[:, :2] + 0.3 * action
        reward = self.task.reward(torch.from_numpy(prev), torch.from_numpy(action),
                                  torch.from_numpy(nxt), torch.from_numpy(self.goal)).numpy()
        self.steps += 1
        if self.nan_after is not None and self.steps > self.nan_after:
            reward = np.full_like(reward, np.nan)
        self.t += 1
        self.ret += reward
        term = np.abs(nxt[:, :2]).max(axis=1) > 2.0
        trunc = self.t >= self.max_episode_steps
        done = term | trunc
        nan = np.full(self.num_envs, np.nan, dtype=np.float32)
        info = {"final_state": nxt.copy(), "success": np.zeros(self.num_envs, dtype=bool),
                "episode_return": np.where(done, self.ret, nan).astype(np.float32),
                "episode_length": np.where(done, self.t, nan).astype(np.float32),
                "episode_successes": np.where(done, 0.0, nan).astype(np.float32)}
        self.state = nxt
        if done.any():
            self._new(np.flatnonzero(done))
        return StepResult(self.state.copy(), self.goal.copy(), reward.astype(np.float32),
                          term, trunc, info)

    def close(self):
        self.closed = True
