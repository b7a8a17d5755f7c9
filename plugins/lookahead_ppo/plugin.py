"""The ``ppo`` policy plugin: factory and the trained policy."""

from __future__ import annotations

from pathlib import Path

import torch

from lookahead_cli.contracts import Policy, PolicyPlugin, TrainContext, VectorEnv
from lookahead_cli.errors import UserError

from . import checkpoint as ckpt
from .config import PPOOptions
from .modules import ActorCritic, diag_gaussian
from .runner import OnPolicyRunner


class PPOPolicy(Policy):
    """A PPO actor-critic ready to act and to be planned with (with the optional
    capabilities ``TrainingOutcome``, ``Discounted``, ``OnDevice`` and ``ParameterCount``
    of :mod:`lookahead_cli.contracts`).

    Args:
        model: the actor-critic (with its normalisers).
        options: the options it was built from.
    """

    def __init__(self, model: ActorCritic, options: PPOOptions) -> None:
        self.model = model
        self.options = options
        self.obs_size = model.obs_size
        self.action_size = model.action_size
        #: "finished" or "stopped" after training; None for a loaded policy.
        self.status: str | None = None
        #: Environment steps the policy was trained for (0 when unknown).
        self.trained_steps = 0

    @property
    def device(self) -> torch.device:
        return self.model.reward_scale.device

    @property
    def gamma(self) -> float:
        """The discount the value function was trained with (the planner's default)."""
        return float(self.options.gamma)

    def num_parameters(self) -> int:
        """Scalars in the actor-critic (benchmarks report it)."""
        return sum(p.numel() for p in self.model.parameters())

    def _forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        if obs.ndim != 2 or obs.shape[-1] != self.obs_size:
            raise UserError(f"ppo policy: observations must be [B, {self.obs_size}], "
                            f"got {list(obs.shape)}")
        obs = obs.to(self.device, torch.float32)
        return self.model(self.model.normalize_obs(obs))

    @torch.no_grad()
    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        """Actions in ``[-1, 1]``: the mean when ``deterministic``, else a sample."""
        self.model.eval()
        mu, log_std, _ = self._forward(obs)
        action = mu if deterministic else mu + log_std.exp() * torch.randn_like(mu)
        return action.clamp(-1.0, 1.0)

    @torch.no_grad()
    def distribution_and_value(
        self, obs: torch.Tensor
    ) -> tuple[torch.distributions.Distribution, torch.Tensor]:
        """``pi(.|obs)`` over pre-clip actions and ``V(obs)`` in reward units, one pass.

        The observation normaliser is applied; the value is de-normalised and divided by
        the training reward scale, so it is in the units of ``task.reward``.
        """
        self.model.eval()
        mu, log_std, value_n = self._forward(obs)
        value = self.model.value_to_reward_units(self.model.denormalize_value(value_n))
        return diag_gaussian(mu, log_std), value

    def save(self, directory: Path) -> None:
        """Write ``model.safetensors`` and ``policy.json`` into ``directory``."""
        ckpt.write_directory(Path(directory), ckpt.policy_files(self.model, self.options))


class PPOPlugin(PolicyPlugin):
    """PPO actor-critic (shared trunk, separate mean and std heads), rl_games-style."""

    Options = PPOOptions
    summary = "PPO actor-critic with GAE, KL-adaptive LR, obs/value normalisation."
    #: ``train-policy --demos``: behaviour cloning before and during PPO (:mod:`.demos`).
    learns_from_demonstrations = True
    #: ``train-policy --init-from``: a fresh run starts from another ppo policy's networks.
    warm_starts = True

    def train(self, env: VectorEnv, options: PPOOptions, ctx: TrainContext) -> PPOPolicy:
        """Train on ``env`` until ``ctx.total_steps``; checkpoints in ``<run>/checkpoints``.

        Raises:
            UserError: a non-finite loss (the last good checkpoint is kept) or a resume
                checkpoint that does not match.
        """
        if not isinstance(options, PPOOptions):
            options = PPOOptions.model_validate(options)
        runner = OnPolicyRunner(env, options, ctx)
        status = runner.learn()
        policy = PPOPolicy(runner.model.eval(), options)
        policy.status = status
        policy.trained_steps = runner.step
        return policy

    def load(self, directory: Path, device: torch.device) -> PPOPolicy:
        """Load a policy directory or any checkpoint directory."""
        model, options, meta = ckpt.read_policy(Path(directory), torch.device(device))
        return PPOPolicy(model, options)
