"""The ``gym`` simulator plugin: any gymnasium environment with Box spaces.

It lets users run the policy plugins on standard tasks (``Pendulum-v1``, ...). The
state is the environment's (flattened) observation; there is no goal; actions in
``[-1, 1]`` are mapped affinely onto the environment's action bounds. Copies run in
this process, one after the other, with same-step autoreset.

The reward of a gymnasium environment is not a function the planner can call, so this
plugin's task cannot score imagined transitions: its ``reward`` raises an error.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from pydantic import Field

from lookahead_cli.config import Options
from lookahead_cli.contracts import SimulatorPlugin, StateLayout, StepResult, Task, VectorEnv
from lookahead_cli.errors import UserError


class GymOptions(Options):
    """Options of the ``gym`` simulator."""

    env_id: str = Field("Pendulum-v1", description="gymnasium environment id (Box "
                        "observation and action spaces).")
    max_episode_steps: int | None = Field(None, gt=0, description="Time limit in steps "
                                          "(None: the environment's registered limit).")
    env_kwargs: dict[str, float | int | bool | str] = Field(
        default_factory=dict, description="Keyword arguments for gymnasium.make.")


def _make(options: GymOptions) -> Any:
    import gymnasium as gym

    try:
        env = gym.make(options.env_id, max_episode_steps=options.max_episode_steps,
                       **options.env_kwargs)
    except Exception as exc:  # noqa: BLE001 - gymnasium raises many kinds
        raise UserError(f"sim.options.env_id {options.env_id!r}: gymnasium cannot make it: "
                        f"{type(exc).__name__}: {exc}") from exc
    for name, space in (("observation", env.observation_space), ("action", env.action_space)):
        if not isinstance(space, gym.spaces.Box):
            env.close()
            raise UserError(f"sim.options.env_id {options.env_id!r}: its {name} space is "
                            f"{type(space).__name__}, the gym plugin needs Box spaces")
    return env


class GymTask(Task):
    """The task of a gymnasium environment: observation = state, no goal.

    Args:
        obs_size: flattened observation length.
        action_size: flattened action length.
        env_id: for messages and descriptions.
    """

    def __init__(self, obs_size: int, action_size: int, env_id: str) -> None:
        self.layout = StateLayout((("observation", obs_size),))
        self.action_size = action_size
        self.goal_size = 0
        self.obs_size = obs_size
        self.env_id = env_id

    def observe(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return state

    def reward(self, state: torch.Tensor, action: torch.Tensor, next_state: torch.Tensor,
               goal: torch.Tensor) -> torch.Tensor:
        raise UserError(f"the gym simulator ({self.env_id}) has no reward model: the "
                        "planner needs a task with a reward model (e.g. the pybullet "
                        "simulator)")

    def success(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return torch.zeros(state.shape[0], dtype=torch.bool, device=state.device)

    def fallen(self, state: torch.Tensor) -> torch.Tensor:
        return torch.zeros(state.shape[0], dtype=torch.bool, device=state.device)

    def describe(self) -> dict[str, Any]:
        return {"env_id": self.env_id}


class GymVectorEnv(VectorEnv):
    """``num_envs`` copies of a gymnasium environment stepped in this process.

    Args:
        options: the plugin options.
        num_envs: number of copies.
    """

    def __init__(self, options: GymOptions, num_envs: int) -> None:
        self.envs = [_make(options) for _ in range(num_envs)]
        first = self.envs[0]
        obs_size = int(np.prod(first.observation_space.shape))
        space = first.action_space
        self.task = GymTask(obs_size, int(np.prod(space.shape)), options.env_id)
        self.num_envs = num_envs
        self.max_episode_steps = int(first.spec.max_episode_steps or 0) if first.spec else 0
        self.control_dt = float(getattr(first.unwrapped, "dt", 1.0))
        low = np.asarray(space.low, dtype=np.float64).reshape(-1)
        high = np.asarray(space.high, dtype=np.float64).reshape(-1)
        bounded = np.isfinite(low) & np.isfinite(high)
        self._centre = np.where(bounded, (low + high) / 2, 0.0)
        self._half = np.where(bounded, (high - low) / 2, 1.0)
        self._shape = space.shape
        self._dtype = space.dtype
        self._returns = np.zeros(num_envs, dtype=np.float64)
        self._lengths = np.zeros(num_envs, dtype=np.int64)
        self._state = np.zeros((num_envs, obs_size), dtype=np.float32)

    def _flat(self, obs: Any) -> np.ndarray:
        return np.asarray(obs, dtype=np.float32).reshape(-1)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        for i, env in enumerate(self.envs):
            s = None if seed is None else int(seed) + i
            obs, _ = env.reset(seed=s)
            if s is not None:
                env.action_space.seed(s)
            self._state[i] = self._flat(obs)
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return self._state.copy(), np.zeros((self.num_envs, 0), dtype=np.float32)

    def step(self, action: np.ndarray) -> StepResult:
        action = np.asarray(action, dtype=np.float64).reshape(self.num_envs, -1)
        if action.shape[1] != self.task.action_size:
            raise UserError(f"gym env: actions must be [{self.num_envs}, "
                            f"{self.task.action_size}], got {list(action.shape)}")
        scaled = self._centre + np.clip(action, -1.0, 1.0) * self._half
        n = self.num_envs
        reward = np.zeros(n, dtype=np.float32)
        term = np.zeros(n, dtype=bool)
        trunc = np.zeros(n, dtype=bool)
        final = self._state.copy()
        nan = np.full(n, np.nan, dtype=np.float32)
        ep_ret, ep_len, ep_succ = nan.copy(), nan.copy(), nan.copy()
        for i, env in enumerate(self.envs):
            a = scaled[i].reshape(self._shape).astype(self._dtype)
            obs, r, te, tr, _info = env.step(a)
            reward[i] = float(r)
            term[i], trunc[i] = bool(te), bool(tr)
            self._returns[i] += float(r)
            self._lengths[i] += 1
            flat = self._flat(obs)
            final[i] = flat
            if te or tr:
                ep_ret[i], ep_len[i], ep_succ[i] = self._returns[i], self._lengths[i], 0.0
                self._returns[i], self._lengths[i] = 0.0, 0
                obs, _ = env.reset()
                flat = self._flat(obs)
            self._state[i] = flat
        info = {"final_state": final, "success": np.zeros(n, dtype=bool),
                "episode_return": ep_ret, "episode_length": ep_len,
                "episode_successes": ep_succ}
        return StepResult(self._state.copy(), np.zeros((n, 0), dtype=np.float32), reward,
                          term, trunc, info)

    def render(self, index: int = 0, width: int = 320, height: int = 240) -> np.ndarray:
        raise NotImplementedError("the gym simulator does not render")

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []


class GymSimulator(SimulatorPlugin):
    """gymnasium adapter: any Box-space environment id as a VectorEnv."""

    Options = GymOptions
    summary = "Any gymnasium Box environment (e.g. Pendulum-v1), for testing policy plugins."

    def make_task(self, options: GymOptions) -> GymTask:
        env = _make(options)
        try:
            obs = int(np.prod(env.observation_space.shape))
            act = int(np.prod(env.action_space.shape))
        finally:
            env.close()
        return GymTask(obs, act, options.env_id)

    def make_env(self, options: GymOptions, num_envs: int, seed: int) -> GymVectorEnv:
        if num_envs <= 0:
            raise UserError(f"num_envs must be positive, got {num_envs}")
        env = GymVectorEnv(options, num_envs)
        env.reset(seed=seed)
        return env
