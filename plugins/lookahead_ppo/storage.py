"""Rollout storage and generalised advantage estimation.

The buffer holds one rollout of ``horizon`` steps of ``num_envs`` copies, time first:
``[T, N, ...]``. Observations are stored already normalised (with the statistics the
policy used when it acted), so the first mini-batch of an update sees ratios of exactly 1.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import torch


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    last_values: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    final_values: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns by GAE, with time-limit bootstrapping.

    At step ``t`` the value of what follows is

    * ``0`` where the episode terminated (a fall: nothing follows),
    * ``final_values[t]`` (``V`` of the pre-reset final observation) where it was
      truncated by the time limit and not terminated,
    * ``values[t + 1]`` otherwise (``last_values`` after the last step).

    ``delta_t = r_t + gamma * next_t - V_t``; ``A_t = delta_t + gamma * lam * A_{t+1}``,
    with the recursion cut where the episode ended (terminated or truncated).

    Args:
        rewards, values, final_values: ``[T, N]``.
        last_values: ``[N]``, the value of the observation after the last step.
        terminated, truncated: ``[T, N]`` bool.
        gamma: discount.
        lam: GAE lambda.

    Returns:
        ``(advantages, returns)``, each ``[T, N]``; ``returns = advantages + values``.
    """
    horizon = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    next_adv = torch.zeros_like(last_values)
    next_values = last_values
    for t in reversed(range(horizon)):
        term = terminated[t].to(rewards.dtype)
        done = (terminated[t] | truncated[t]).to(rewards.dtype)
        trunc_only = truncated[t].to(rewards.dtype) * (1.0 - term)
        following = (1.0 - done) * next_values + trunc_only * final_values[t]
        delta = rewards[t] + gamma * following - values[t]
        next_adv = delta + gamma * lam * (1.0 - done) * next_adv
        advantages[t] = next_adv
        next_values = values[t]
    return advantages, advantages + values


@dataclass
class Batch:
    """One mini-batch, flat ``[B, ...]``."""

    obs_n: torch.Tensor
    actions: torch.Tensor
    log_probs: torch.Tensor
    mu: torch.Tensor
    log_std: torch.Tensor
    values: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor


class RolloutStorage:
    """Fixed-size rollout buffer.

    Args:
        horizon: steps per environment.
        num_envs: environment copies.
        obs_size: observation length.
        action_size: action length.
        device: where the tensors live.
    """

    def __init__(
        self, horizon: int, num_envs: int, obs_size: int, action_size: int,
        device: torch.device,
    ) -> None:
        self.horizon = horizon
        self.num_envs = num_envs

        def z(*shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
            return torch.zeros(horizon, num_envs, *shape, dtype=dtype, device=device)

        self.obs_n = z(obs_size)
        self.actions = z(action_size)
        self.mu = z(action_size)
        self.log_std = z(action_size)
        self.log_probs = z()
        self.values = z()
        self.rewards = z()
        self.final_values = z()
        self.terminated = z(dtype=torch.bool)
        self.truncated = z(dtype=torch.bool)
        self.advantages = z()
        self.returns = z()
        self.step = 0

    def add_policy(
        self, t: int, rows: torch.Tensor | slice, obs_n: torch.Tensor,
        actions: torch.Tensor, log_probs: torch.Tensor, mu: torch.Tensor,
        log_std: torch.Tensor, values: torch.Tensor,
    ) -> None:
        """Store what the policy did at step ``t`` for copies ``rows``."""
        self.obs_n[t, rows] = obs_n
        self.actions[t, rows] = actions
        self.log_probs[t, rows] = log_probs
        self.mu[t, rows] = mu
        self.log_std[t, rows] = log_std
        self.values[t, rows] = values

    def add_outcome(
        self, t: int, rows: torch.Tensor | slice, rewards: torch.Tensor,
        terminated: torch.Tensor, truncated: torch.Tensor, final_values: torch.Tensor,
    ) -> None:
        """Store what followed step ``t`` for copies ``rows``."""
        self.rewards[t, rows] = rewards
        self.terminated[t, rows] = terminated
        self.truncated[t, rows] = truncated
        self.final_values[t, rows] = final_values

    def mark_full(self) -> None:
        """Declare every step stored (after :meth:`add_policy`/:meth:`add_outcome`)."""
        self.step = self.horizon

    def clear(self) -> None:
        self.step = 0

    def compute_returns(self, last_values: torch.Tensor, gamma: float, lam: float) -> None:
        """Fill ``advantages`` and ``returns`` by :func:`compute_gae`."""
        self.advantages, self.returns = compute_gae(
            self.rewards, self.values, last_values, self.terminated, self.truncated,
            self.final_values, gamma, lam,
        )

    def minibatches(
        self, num_minibatches: int, generator: torch.Generator, advantages: torch.Tensor,
        returns: torch.Tensor, values: torch.Tensor,
    ) -> Iterator[Batch]:
        """One shuffled pass over the rollout in ``num_minibatches`` mini-batches.

        Args:
            num_minibatches: how many mini-batches (the last one takes the remainder).
            generator: the shuffle's random generator.
            advantages, returns, values: flat ``[T * N]`` tensors to serve (already
                normalised as the update wants them).
        """
        total = self.horizon * self.num_envs
        perm = torch.randperm(total, generator=generator, device="cpu").to(self.obs_n.device)
        size = max(1, total // num_minibatches)
        flat = {
            "obs_n": self.obs_n.reshape(total, -1),
            "actions": self.actions.reshape(total, -1),
            "mu": self.mu.reshape(total, -1),
            "log_std": self.log_std.reshape(total, -1),
            "log_probs": self.log_probs.reshape(total),
        }
        for i in range(num_minibatches):
            idx = perm[i * size: total if i == num_minibatches - 1 else (i + 1) * size]
            if idx.numel() == 0:
                continue
            yield Batch(
                obs_n=flat["obs_n"][idx], actions=flat["actions"][idx],
                log_probs=flat["log_probs"][idx], mu=flat["mu"][idx],
                log_std=flat["log_std"][idx], values=values[idx],
                advantages=advantages[idx], returns=returns[idx],
            )
