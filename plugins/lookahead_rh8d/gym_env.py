"""The single-environment gymnasium form of the in-hand task."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from .episodes import EnvBatch, PhysicsBuilder


class InHandEnv(gym.Env):
    """One hand, gymnasium style: observations are ``task.observe(state, goal)``.

    ``info`` carries the raw ``state`` and ``goal`` and, each step, ``success``. An
    episode ends when the object falls (``terminated``) or the time runs out
    (``truncated``); call :meth:`reset` then.

    Args:
        builder: builds the one copy, in this process (``num_workers`` is ignored).
        render_mode: ``None`` or ``"rgb_array"``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, builder: PhysicsBuilder, render_mode: str | None = None) -> None:
        super().__init__()
        options = builder.options
        self.batch = EnvBatch(options, builder(1), [0], autoreset=False)
        self.task = self.batch.task
        self.render_mode = render_mode
        self.metadata = {**self.metadata,
                         "render_fps": round(1.0 / (options.timestep * options.substeps))}
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.task.obs_size,),
                                                dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.task.action_size,),
                                           dtype=np.float32)
        self._needs_reset = True

    def _obs(self) -> np.ndarray:
        with torch.no_grad():
            obs = self.task.observe(torch.from_numpy(self.batch.state),
                                    torch.from_numpy(self.batch.goal))
        return obs[0].numpy().astype(np.float32)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self.batch.seed(seed)
        self.batch.reset_one(0)
        self._needs_reset = False
        return self._obs(), {"state": self.batch.state[0].copy(),
                             "goal": self.batch.goal[0].copy()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        out = self.batch.step(np.asarray(action, dtype=np.float32).reshape(1, -1))
        terminated = bool(out["terminated"][0])
        truncated = bool(out["truncated"][0])
        self._needs_reset = terminated or truncated
        info = {"state": out["state"][0], "goal": out["goal"][0],
                "success": bool(out["success"][0])}
        return self._obs(), float(out["reward"][0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self.batch.render(0, 320, 240)

    def close(self) -> None:
        self.batch.close()
