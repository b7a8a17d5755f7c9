"""Environments for the training-loop tests, on the point task of :mod:`tests.fakes.point`:
``PointEnv`` (random starts, episode statistics, NaN rewards on demand) and
``RowClockEnv`` (rows that count their own steps, stepped in groups)."""

from __future__ import annotations

import numpy as np
import torch

from lookahead_cli.contracts import StepResult, VectorEnv
from tests.fakes.point import PointTask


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


class RowClockEnv(VectorEnv):
    """Copies that are clocks, stepped in interleaved groups (``step_async``/``step_wait``).

    Row ``i``'s state is ``[i, t, a0, a1]``: its own step count ``t`` within the episode
    and the last action; the goal is ``[i, 0]``; the reward of a step is ``i + t / 100``
    with ``t`` after the step; an episode is truncated at ``max_episode_steps`` and reset
    in the same step. Every row depends only on its own actions, so a trainer's
    bookkeeping of groups can be checked row by row.
    """

    def __init__(self, num_envs: int = 6, max_episode_steps: int = 5) -> None:
        self.num_envs = num_envs
        self.task = PointTask()
        self.max_episode_steps = max_episode_steps
        self.control_dt = 0.1
        self.groups = [np.arange(num_envs)]
        self.in_flight: list[tuple[int, np.ndarray]] = []
        self.calls: list[int] = []  # the groups waited, in order

    def reset(self, seed=None):
        n = self.num_envs
        self.state = np.zeros((n, 4), dtype=np.float32)
        self.state[:, 0] = np.arange(n)
        self.goal = np.zeros((n, 2), dtype=np.float32)
        self.goal[:, 0] = np.arange(n)
        return self.state.copy(), self.goal.copy()

    def _step_rows(self, rows: np.ndarray, action: np.ndarray) -> StepResult:
        nxt = self.state[rows].copy()
        nxt[:, 1] += 1
        nxt[:, 2:] = action
        reward = (nxt[:, 0] + nxt[:, 1] / 100).astype(np.float32)
        trunc = nxt[:, 1] >= self.max_episode_steps
        term = np.zeros(len(rows), dtype=bool)
        nan = np.full(len(rows), np.nan, dtype=np.float32)
        info = {"final_state": nxt.copy(), "success": term.copy(),
                "episode_return": np.where(trunc, 0.0, nan).astype(np.float32),
                "episode_length": np.where(trunc, nxt[:, 1], nan).astype(np.float32),
                "episode_successes": np.where(trunc, 0.0, nan).astype(np.float32)}
        nxt[trunc, 1:] = 0.0
        self.state[rows] = nxt
        return StepResult(nxt.copy(), self.goal[rows].copy(), reward, term, trunc, info)

    def step(self, action):
        return self._step_rows(np.arange(self.num_envs), np.asarray(action, np.float32))

    def row_groups(self, parts):
        self.groups = [np.arange(g, self.num_envs, parts) for g in range(parts)]
        return [g.copy() for g in self.groups]

    def step_async(self, group, action):
        self.in_flight.append((group, np.asarray(action, np.float32)))

    def step_wait(self, group):
        g, action = self.in_flight.pop(0)
        assert g == group, "groups waited out of order"
        self.calls.append(g)
        return self._step_rows(self.groups[g], action)
