"""The point-mass simulator plugin: a vectorized numpy environment, no processes."""

from __future__ import annotations

import numpy as np
import torch
from pydantic import Field

from lookahead_cli.config import Options
from lookahead_cli.contracts import SimulatorPlugin, StepResult, VectorEnv

from .task import PointMassTask, PointMassTaskOptions


class PointMassOptions(Options):
    """Options of the point-mass simulator."""

    dt: float = Field(0.05, gt=0, description="Seconds per control step.")
    force_gain: float = Field(2.0, gt=0, description="Acceleration per unit action (m/s^2).")
    damping: float = Field(1.0, ge=0, description="Velocity damping (1/s).")
    goal_range: float = Field(0.8, gt=0, description="Goals are drawn in [-r, r]^2.")
    task: PointMassTaskOptions = Field(default_factory=PointMassTaskOptions,
                                       description="Reward and episode settings.")


class PointMassEnv(VectorEnv):
    """``num_envs`` point masses stepped together with numpy."""

    def __init__(self, options: PointMassOptions, num_envs: int, seed: int) -> None:
        self.options = options
        self.num_envs = num_envs
        self.task = PointMassTask(options.task)
        self.max_episode_steps = options.task.max_episode_steps
        self.control_dt = options.dt
        self._rng = np.random.default_rng(seed)
        self._state = np.zeros((num_envs, self.task.layout.size), np.float32)
        self._goal = np.zeros((num_envs, 2), np.float32)
        self._ret = np.zeros(num_envs)
        self._len = np.zeros(num_envs, np.int64)
        self._succ = np.zeros(num_envs)

    def _reset_rows(self, rows: np.ndarray) -> None:
        k = int(rows.sum())
        r = self.options.goal_range
        self._state[rows] = 0.0
        self._state[rows, 0:2] = self._rng.uniform(-r, r, (k, 2))
        self._goal[rows] = self._rng.uniform(-r, r, (k, 2))
        self._ret[rows] = 0.0
        self._len[rows] = 0
        self._succ[rows] = 0.0

    def reset(self, seed: int | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._reset_rows(np.ones(self.num_envs, bool))
        return self._state.copy(), self._goal.copy()

    def step(self, action: np.ndarray) -> StepResult:
        o = self.options
        a = np.clip(np.asarray(action, np.float32), -1.0, 1.0)
        prev, goal = self._state.copy(), self._goal.copy()
        nxt = prev.copy()
        vel = prev[:, 2:4] + o.dt * (o.force_gain * a - o.damping * prev[:, 2:4])
        nxt[:, 0:2] = prev[:, 0:2] + o.dt * vel
        nxt[:, 2:4] = vel
        nxt[:, 4:6] = a
        t = lambda x: torch.from_numpy(np.ascontiguousarray(x))  # noqa: E731
        reward = self.task.reward(t(prev), t(a), t(nxt), t(goal)).numpy().astype(np.float32)
        success = self.task.success(t(nxt), t(goal)).numpy()
        terminated = self.task.fallen(t(nxt)).numpy()
        self._len += 1
        self._ret += reward
        self._succ += success
        truncated = (self._len >= self.max_episode_steps) & ~terminated
        done = terminated | truncated
        nan = np.full(self.num_envs, np.nan, np.float32)
        info = {
            "final_state": nxt.copy(),
            "success": success,
            "episode_return": np.where(done, self._ret, nan).astype(np.float32),
            "episode_length": np.where(done, self._len, nan).astype(np.float32),
            "episode_successes": np.where(done, self._succ, nan).astype(np.float32),
        }
        self._state = nxt
        k = int(success.sum())
        if k:
            r = o.goal_range
            self._goal[success] = self._rng.uniform(-r, r, (k, 2))
        if done.any():
            self._reset_rows(done)
        return StepResult(self._state.copy(), self._goal.copy(), reward, terminated,
                          truncated, info)


class PointMassSimulator(SimulatorPlugin):
    """Factory the ``pointmass`` entry point names."""

    Options = PointMassOptions
    summary = "Template plugin: a 2-D point mass reaching goal positions (numpy)."

    def make_task(self, options: PointMassOptions) -> PointMassTask:
        return PointMassTask(options.task)

    def make_env(self, options: PointMassOptions, num_envs: int, seed: int) -> PointMassEnv:
        return PointMassEnv(options, num_envs, seed)
