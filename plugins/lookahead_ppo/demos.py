"""Behaviour cloning from a teacher's demonstrations, before and during PPO.

After DAPG (Rajeswaran et al. 2018, "Learning Complex Dexterous Manipulation with Deep
Reinforcement Learning and Demonstrations"): the policy is first fitted to the
demonstrations, then PPO's loss gets a cloning term whose weight decays geometrically
with the iterations, so the teacher guides early exploration and PPO's own returns take
over. Here the cloning term is the squared error of the policy's *mean* action against
the teacher's (the standard deviation stays PPO's to learn, or is pulled towards
``bc_pretrain_std`` while pretraining).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from lookahead_cli.contracts import Demonstrations, Task

from .config import PPOOptions
from .modules import ActorCritic


class DemoSet:
    """Observations and actions of a teacher, kept on the learner's device.

    Args:
        demos: the rows the core loaded (layout checked).
        task: the task that turns states and goals into observations.
        device: where the learner computes.
    """

    def __init__(self, demos: Demonstrations, task: Task, device: torch.device) -> None:
        state = torch.as_tensor(demos.state, dtype=torch.float32, device=device)
        goal = torch.as_tensor(demos.goal, dtype=torch.float32, device=device)
        with torch.no_grad():
            self.obs = task.observe(state, goal).float()
        self.action = torch.as_tensor(np.clip(demos.action, -1.0, 1.0), dtype=torch.float32,
                                      device=device)
        self.source = demos.source

    def __len__(self) -> int:
        return int(self.obs.shape[0])

    def sample(self, generator: torch.Generator, size: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``size`` rows drawn with replacement: ``(raw observations, actions)``."""
        idx = torch.randint(len(self), (size,), generator=generator).to(self.obs.device)
        return self.obs[idx], self.action[idx]


def cloning_loss(model: ActorCritic, obs: torch.Tensor, action: torch.Tensor
                 ) -> torch.Tensor:
    """Mean squared error of the policy's mean on raw observations against ``action``."""
    mu, _log_std, _value = model(model.normalize_obs(obs))
    return (mu - action).pow(2).mean()


def cloning_weight(options: PPOOptions, iteration: int) -> float:
    """The cloning term's weight at PPO iteration ``iteration`` (0 from the first)."""
    return float(options.bc_coef * options.bc_decay ** iteration)


def pretrain(model: ActorCritic, demos: DemoSet, options: PPOOptions,
             generator: torch.Generator) -> dict[str, float]:
    """Fit the policy's mean (and optionally its std) to the demonstrations.

    Folds the demonstrations' observations into the observation normaliser first (when
    ``normalize_input``), then runs ``bc_pretrain_epochs`` passes of mini-batches of
    ``bc_batch_size`` with Adam at ``learning_rate``. The value head is not trained.

    Returns:
        ``bc_pretrain_loss`` (the last pass's mean) and ``bc_pretrain_first_loss``.
    """
    if options.normalize_input:
        model.obs_norm.update(demos.obs)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=options.learning_rate, eps=1e-8)
    target = (math.log(options.bc_pretrain_std) if options.bc_pretrain_std is not None
              else None)
    batches = max(1, math.ceil(len(demos) / options.bc_batch_size))
    first = last = float("nan")
    for epoch in range(options.bc_pretrain_epochs):
        total = 0.0
        for _ in range(batches):
            obs, action = demos.sample(generator, options.bc_batch_size)
            mu, log_std, _ = model(model.normalize_obs(obs))
            loss = (mu - action).pow(2).mean()
            total += float(loss.detach())
            if target is not None:
                loss = loss + (log_std - target).pow(2).mean()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, options.max_grad_norm)
            optimizer.step()
        last = total / batches
        if epoch == 0:
            first = last
    return {"bc_pretrain_first_loss": first, "bc_pretrain_loss": last}
