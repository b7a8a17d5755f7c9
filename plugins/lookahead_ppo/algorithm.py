"""PPO: acting during rollouts and the clipped-surrogate update.

Losses follow rl_games' ``a2c_continuous`` (which trains IsaacGymEnvs' in-hand tasks):
``loss = L_clip + critic_coef * 0.5 * L_value - entropy_coef * H + bounds_coef * L_bound``,
with value clipping, advantages standardised over the rollout, value targets in the
running-normalised space and the KL-adaptive learning rate updated once per mini-epoch.
With demonstrations, ``+ w_k * L_bc`` (:mod:`.demos`, DAPG's decaying cloning term).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from .config import PPOOptions
from .demos import DemoSet, cloning_loss
from .modules import ActorCritic
from .storage import RolloutStorage


class NonFiniteLoss(RuntimeError):
    """The loss or the gradient norm is NaN or infinite; the update was not applied."""

    def __init__(self, what: str, value: float) -> None:
        super().__init__(f"non-finite {what} ({value})")
        self.what = what
        self.value = value


def clipped_surrogate_loss(
    log_probs: torch.Tensor, old_log_probs: torch.Tensor, advantages: torch.Tensor,
    clip: float,
) -> torch.Tensor:
    """PPO's clipped policy loss ``mean(max(-A r, -A clip(r, 1-e, 1+e)))``."""
    ratio = torch.exp(log_probs - old_log_probs)
    unclipped = -advantages * ratio
    clipped = -advantages * ratio.clamp(1.0 - clip, 1.0 + clip)
    return torch.max(unclipped, clipped).mean()


def value_loss(
    values: torch.Tensor, old_values: torch.Tensor, returns: torch.Tensor, clip: float,
    clip_value: bool,
) -> torch.Tensor:
    """Squared value error, the pessimistic one of clipped and unclipped when clipping."""
    err = (values - returns).pow(2)
    if not clip_value:
        return err.mean()
    clipped = old_values + (values - old_values).clamp(-clip, clip)
    return torch.max(err, (clipped - returns).pow(2)).mean()


def bounds_loss(mu: torch.Tensor, bound: float = 1.1) -> torch.Tensor:
    """Penalty on action means outside ``[-bound, bound]`` (rl_games' soft bound)."""
    high = (mu - bound).clamp(min=0).pow(2)
    low = (-bound - mu).clamp(min=0).pow(2)
    return (high + low).sum(-1).mean()


def mean_saturation(mu: torch.Tensor, bound: float = 1.0) -> float:
    """Share of action means outside ``[-bound, bound]``. The environment clamps actions
    to the bounds, so past them every sample near the mean gives the hand the same bound:
    that component has stopped exploring, and only the bounds loss pulls it back."""
    return float((mu.abs() > bound).float().mean()) if mu.numel() else 0.0


_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def gaussian_log_prob(x: torch.Tensor, mu: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """Log-density of a diagonal Gaussian, summed over the last dimension ``[B]``.

    The same as ``diag_gaussian(mu, log_std).log_prob(x)``, without the
    ``torch.distributions`` bookkeeping (this runs on every mini-batch and every step).
    """
    z = (x - mu) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - _LOG_SQRT_2PI).sum(-1)


def gaussian_entropy(log_std: torch.Tensor) -> torch.Tensor:
    """Entropy of a diagonal Gaussian, summed over the last dimension ``[B]``."""
    return (log_std + 0.5 + _LOG_SQRT_2PI).sum(-1)


def gaussian_kl(
    mu0: torch.Tensor, log_std0: torch.Tensor, mu1: torch.Tensor, log_std1: torch.Tensor
) -> torch.Tensor:
    """``KL(N0 || N1)`` of diagonal Gaussians, summed over actions, mean over the batch."""
    var0 = (2 * log_std0).exp()
    var1 = (2 * log_std1).exp()
    kl = log_std1 - log_std0 + (var0 + (mu0 - mu1).pow(2)) / (2 * var1) - 0.5
    return kl.sum(-1).mean()


def adaptive_lr(lr: float, kl: float, threshold: float, min_lr: float, max_lr: float) -> float:
    """rl_games' adaptive schedule: /1.5 when KL > 2x threshold, x1.5 when < 0.5x."""
    if kl > 2.0 * threshold:
        lr = max(lr / 1.5, min_lr)
    if kl < 0.5 * threshold:
        lr = min(lr * 1.5, max_lr)
    return lr


@dataclass
class ActOutput:
    """What the rollout stores for one step."""

    actions: torch.Tensor  # pre-clip samples [N, A]
    log_probs: torch.Tensor  # [N]
    mu: torch.Tensor
    log_std: torch.Tensor
    values: torch.Tensor  # scaled-reward units [N]


class PPO:
    """The PPO learner: a model, its optimiser and the update rule.

    Args:
        model: the actor-critic.
        options: the plugin options.
        generator: the random generator for action noise and shuffles.
    """

    def __init__(self, model: ActorCritic, options: PPOOptions, generator: torch.Generator):
        self.model = model
        self.opt = options
        self.generator = generator
        self.lr = options.learning_rate
        self.params = [p for p in model.parameters() if p.requires_grad]
        self.optimizer = torch.optim.Adam(self.params, lr=self.lr, eps=1e-8, foreach=True)

    @torch.no_grad()
    def act(self, obs_n: torch.Tensor) -> ActOutput:
        """Sample actions for normalised observations."""
        mu, log_std, value_n = self.model(obs_n)
        noise = torch.randn(mu.shape, generator=self.generator, device="cpu").to(mu.device)
        actions = mu + log_std.exp() * noise
        # log N(mu + std * z; mu, std) = -z^2 / 2 - log std - log sqrt(2 pi)
        log_probs = (-0.5 * noise.pow(2) - log_std).sum(-1) - _LOG_SQRT_2PI * mu.shape[-1]
        return ActOutput(actions, log_probs, mu, log_std, self.model.denormalize_value(value_n))

    @torch.no_grad()
    def value(self, obs_n: torch.Tensor) -> torch.Tensor:
        """``V`` in scaled-reward units for normalised observations."""
        return self.model.denormalize_value(self.model(obs_n)[2])

    def set_lr(self, lr: float) -> None:
        self.lr = lr
        for group in self.optimizer.param_groups:
            group["lr"] = lr

    def update(self, storage: RolloutStorage, demos: DemoSet | None = None,
               bc_weight: float = 0.0) -> dict[str, float]:
        """Mini-epochs of mini-batch updates on a full rollout (returns computed).

        Args:
            storage: the rollout.
            demos: demonstrations for the cloning term (``None``: plain PPO).
            bc_weight: the cloning term's weight this iteration (0: not computed).

        Returns:
            Mean losses, KL, entropy, clip fraction, learning rate and action std (and
            ``bc_loss``, ``bc_weight`` with demonstrations).

        Raises:
            NonFiniteLoss: before applying a step whose loss or gradient is not finite.
        """
        o = self.opt
        model = self.model
        total = storage.horizon * storage.num_envs
        returns = storage.returns.reshape(total)
        values = storage.values.reshape(total)
        advantages = storage.advantages.reshape(total)
        if o.normalize_advantage and total > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        if o.normalize_value:
            model.value_norm.update(returns.unsqueeze(-1))
        returns_n = model.normalize_value_target(returns)
        values_n = model.normalize_value_target(values)
        sums = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0, "bounds_loss": 0.0,
                "kl": 0.0, "clip_fraction": 0.0, "grad_norm": 0.0}
        cloning = demos is not None and bc_weight > 0
        if cloning:
            sums["bc_loss"] = 0.0
        count = 0
        for _epoch in range(o.mini_epochs):
            kls: list[float] = []
            for b in storage.minibatches(o.num_minibatches, self.generator, advantages,
                                         returns_n, values_n):
                mu, log_std, value_n = model(b.obs_n)
                log_probs = gaussian_log_prob(b.actions, mu, log_std)
                entropy = gaussian_entropy(log_std).mean()
                a_loss = clipped_surrogate_loss(log_probs, b.log_probs, b.advantages,
                                                o.clip_ratio)
                c_loss = value_loss(value_n, b.values, b.returns, o.clip_ratio, o.clip_value)
                b_loss = bounds_loss(mu) if o.bounds_loss_coef > 0 else mu.new_zeros(())
                loss = (a_loss + o.critic_coef * 0.5 * c_loss - o.entropy_coef * entropy
                        + o.bounds_loss_coef * b_loss)
                if cloning and demos is not None:
                    bc_loss = cloning_loss(model, *demos.sample(self.generator,
                                                                o.bc_batch_size))
                    loss = loss + bc_weight * bc_loss
                    sums["bc_loss"] += float(bc_loss.detach())
                if not torch.isfinite(loss):
                    raise NonFiniteLoss("loss", float(loss.detach()))
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = nn.utils.clip_grad_norm_(self.params, o.max_grad_norm,
                                                     foreach=True)
                if not torch.isfinite(grad_norm):
                    raise NonFiniteLoss("gradient norm", float(grad_norm))
                self.optimizer.step()
                with torch.no_grad():
                    kl = float(gaussian_kl(b.mu, b.log_std, mu, log_std))
                    ratio = torch.exp(log_probs - b.log_probs)
                    clip_frac = float(((ratio - 1.0).abs() > o.clip_ratio).float().mean())
                kls.append(kl)
                for key, val in (("policy_loss", a_loss), ("value_loss", c_loss),
                                 ("entropy", entropy), ("bounds_loss", b_loss)):
                    sums[key] += float(val.detach())
                sums["kl"] += kl
                sums["clip_fraction"] += clip_frac
                sums["grad_norm"] += float(grad_norm)
                count += 1
            if o.lr_schedule == "adaptive" and kls:
                mean_kl = sum(kls) / len(kls)
                if math.isfinite(mean_kl):
                    self.set_lr(adaptive_lr(self.lr, mean_kl, o.kl_threshold, o.min_lr,
                                            o.max_lr))
        out = {k: v / max(count, 1) for k, v in sums.items()}
        out["learning_rate"] = self.lr
        out["action_std"] = float(storage.log_std.exp().mean())
        out["mean_saturation"] = mean_saturation(storage.mu)
        if cloning:
            out["bc_weight"] = bc_weight
        return out
