"""The actor-critic network: a shared trunk, separate mean and std heads, a value head.

Normalisers are part of the module (buffers), so one ``state_dict`` (one safetensors
file) holds everything needed to act: weights, observation statistics, value
statistics and the reward scale the value was learned in.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from lookahead_cli.nn.normalizer import RunningNormalizer

from .config import PPOOptions

_ACTIVATIONS = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}


def mlp(sizes: list[int], activation: str, last_activation: bool) -> nn.Sequential:
    """Linear layers between consecutive ``sizes`` with ``activation`` in between.

    Args:
        sizes: ``[in, hidden..., out]``.
        activation: ``elu``, ``relu`` or ``tanh``.
        last_activation: also apply the activation after the last layer.
    """
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_activation:
            layers.append(_ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


class ActorCritic(nn.Module):
    """Gaussian policy and value function.

    Args:
        obs_size: observation length.
        action_size: action length.
        options: network settings (sizes, activation, std and value modes, clips).

    The forward pass takes *normalised* observations; :meth:`normalize_obs` and
    :meth:`value_to_reward_units` apply the statistics held here.
    """

    def __init__(self, obs_size: int, action_size: int, options: PPOOptions) -> None:
        super().__init__()
        self.obs_size = obs_size
        self.action_size = action_size
        self.std_mode = options.std_mode
        self.min_log_std = options.min_log_std
        self.max_log_std = options.max_log_std
        self.shared_value = options.value_network == "shared"
        act = options.activation
        trunk_out = options.trunk_units[-1]
        self.trunk = mlp([obs_size, *options.trunk_units], act, last_activation=True)
        self.mu_head = mlp([trunk_out, *options.head_units, action_size], act, False)
        init_log_std = math.log(options.init_std)
        if self.std_mode == "head":
            self.std_head = mlp([trunk_out, *options.head_units, action_size], act, False)
            last = self.std_head[-1]
            nn.init.uniform_(last.weight, -1e-3, 1e-3)
            nn.init.constant_(last.bias, init_log_std)
        else:
            self.log_std = nn.Parameter(torch.full((action_size,), init_log_std))
        if self.shared_value:
            self.value_head = nn.Linear(trunk_out, 1)
        else:
            units = options.critic_units or options.trunk_units
            self.critic = mlp([obs_size, *units, 1], act, last_activation=False)
        self.obs_norm = RunningNormalizer(obs_size, clip=options.obs_clip)
        self.value_norm = RunningNormalizer(1, clip=None)
        self.register_buffer("reward_scale", torch.tensor(float(options.reward_scale)))
        self.normalize_input = options.normalize_input
        self.normalize_value = options.normalize_value

    # -- normalisers ------------------------------------------------------------------

    def normalize_obs(self, obs: torch.Tensor) -> torch.Tensor:
        """Observations as the network takes them (identity without normalisation)."""
        return self.obs_norm.normalize(obs) if self.normalize_input else obs

    def denormalize_value(self, value_n: torch.Tensor) -> torch.Tensor:
        """Network value output in scaled-reward units ``[B]``."""
        if not self.normalize_value:
            return value_n
        return self.value_norm.denormalize(value_n.unsqueeze(-1)).squeeze(-1)

    def normalize_value_target(self, value: torch.Tensor) -> torch.Tensor:
        """Scaled-reward values in the network's normalised value space ``[B]``."""
        if not self.normalize_value:
            return value
        return self.value_norm.normalize(value.unsqueeze(-1)).squeeze(-1)

    def value_to_reward_units(self, value: torch.Tensor) -> torch.Tensor:
        """A scaled-reward value in the environment's own reward units."""
        return value / self.reward_scale

    # -- forward ------------------------------------------------------------------------

    def forward(self, obs_n: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Mean ``[B, A]``, log-std ``[B, A]`` and normalised value ``[B]``.

        Args:
            obs_n: normalised observations ``[B, obs_size]``.
        """
        h = self.trunk(obs_n)
        mu = self.mu_head(h)
        if self.std_mode == "head":
            log_std = self.std_head(h)
        else:
            log_std = self.log_std.expand_as(mu)
        log_std = ReturningClamp.apply(log_std, self.min_log_std, self.max_log_std)
        value_n = self.value_head(h) if self.shared_value else self.critic(obs_n)
        return mu, log_std, value_n.squeeze(-1)


class ReturningClamp(torch.autograd.Function):
    """``clamp(x, low, high)`` whose gradient still pulls an out-of-bounds ``x`` back.

    A plain clamp has no gradient past its bounds, so a log-std pushed onto its upper
    bound stays there for good, whatever the loss later wants (seen on Pendulum-v1: the
    std sat at its cap and the return fell back from -250 to -800). Here the gradient
    passes inside the bounds, and outside them only when a descent step moves ``x``
    back towards them; it is blocked where it would push ``x`` further out.
    """

    @staticmethod
    def forward(ctx: object, x: torch.Tensor, low: float, high: float) -> torch.Tensor:
        ctx.save_for_backward(x)
        ctx.low, ctx.high = low, high
        return x.clamp(low, high)

    @staticmethod
    def backward(ctx: object, grad: torch.Tensor) -> tuple[torch.Tensor, None, None]:
        (x,) = ctx.saved_tensors
        blocked = ((x > ctx.high) & (grad < 0)) | ((x < ctx.low) & (grad > 0))
        return grad.masked_fill(blocked, 0.0), None, None


def diag_gaussian(mu: torch.Tensor, log_std: torch.Tensor) -> torch.distributions.Independent:
    """A diagonal Gaussian over the last dimension (``log_prob`` gives ``[B]``)."""
    normal = torch.distributions.Normal(mu, log_std.exp(), validate_args=False)
    return torch.distributions.Independent(normal, 1, validate_args=False)
