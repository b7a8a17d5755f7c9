"""Options of the ``ppo`` policy plugin.

Defaults follow the IsaacGymEnvs in-hand reorientation PPO configurations
(``isaacgymenvs/cfg/train/ShadowHandPPO.yaml`` and ``AllegroHandPPO.yaml``, trained with
rl_games), adapted where a CPU run with tens of environments (instead of 16384) needs
it; each field's description says where its default comes from.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from lookahead_cli.config import Options


class PPOOptions(Options):
    """Network, PPO and checkpoint settings of the ``ppo`` plugin."""

    # -- network ------------------------------------------------------------------------
    trunk_units: list[int] = Field(
        [256, 128, 64],
        min_length=1,
        description="Hidden sizes of the shared MLP trunk. AllegroHandPPO.yaml uses "
        "[512, 256, 128] (ShadowHandPPO.yaml [512, 512, 256, 128]); halved here for CPU, "
        "where that network's update took a quarter of the training time on the hand "
        "(this one ~3x less), below the benchmark-train target of 0.75 of the simulator's "
        "rate. Set [512, 256, 128] for the IsaacGymEnvs network.",
    )
    head_units: list[int] = Field(
        [],
        description="Hidden sizes of each of the two separate heads (mean and standard "
        "deviation) after the trunk; [] makes each head one linear layer, as "
        "rl_games' continuous_a2c_logstd mu head.",
    )
    activation: Literal["elu", "relu", "tanh"] = Field(
        "elu", description="Hidden activation. Source: IsaacGymEnvs mlp.activation elu."
    )
    std_mode: Literal["head", "parameter"] = Field(
        "head",
        description="'head': the standard deviation is a network head on the trunk, as in "
        "the paper (two separate heads for mean and std); 'parameter': a learned "
        "state-independent log-std, as IsaacGymEnvs' fixed_sigma: True.",
    )
    init_std: float = Field(
        1.0, gt=0, description="Initial standard deviation. Source: IsaacGymEnvs "
        "sigma_init const_initializer val 0 (log-std 0, so std 1).",
    )
    min_log_std: float = Field(-5.0, description="Lower clamp of the log-std.")
    max_log_std: float = Field(
        0.0, description="Upper clamp of the log-std: 0 caps the std at 1, the initial "
        "std, since actions are clipped to [-1, 1] (a larger std only saturates them). "
        "The clamp lets the gradient pull a clamped value back inside.",
    )
    value_network: Literal["shared", "separate"] = Field(
        "shared",
        description="'shared': the value is a head on the policy trunk (IsaacGymEnvs "
        "network.separate: False); 'separate': its own MLP of critic_units.",
    )
    critic_units: list[int] | None = Field(
        None, description="Hidden sizes of the separate value network (None: trunk_units)."
    )

    # -- rollout and returns ------------------------------------------------------------
    horizon_length: int = Field(
        64,
        gt=0,
        description="Steps per environment per rollout. IsaacGymEnvs uses 8 with 16384 "
        "environments; on CPU with ~16 environments a longer rollout keeps each update's "
        "batch (num_envs x horizon = 1024) and mini-batches (256) large enough for the "
        "update to cost a small fraction of the simulator's time.",
    )
    step_groups: int = Field(
        1, ge=1, le=16, description="Groups of environment copies stepped in turn: the "
        "policy acts for one group while the simulator steps the others (1: act for all, "
        "then step all). The simulator may offer fewer (PyBullet: one with a single "
        "worker). It pays only with CPU cores to spare beside the simulator's workers; "
        "on 2 cores with 2 workers, 2 groups trained about 20% slower (docs/training.md).",
    )
    gamma: float = Field(0.99, gt=0, le=1, description="Discount. Source: IsaacGymEnvs gamma.")
    gae_lambda: float = Field(
        0.95, ge=0, le=1, description="GAE lambda. Source: IsaacGymEnvs tau 0.95."
    )
    reward_scale: float = Field(
        0.01, gt=0, description="Rewards are multiplied by this for learning. Source: "
        "IsaacGymEnvs reward_shaper.scale_value 0.01.",
    )
    bootstrap_truncation: bool = Field(
        True,
        description="Bootstrap with V(final observation) where an episode hits its time "
        "limit (never where it terminates, e.g. a fall). IsaacGymEnvs value_bootstrap.",
    )

    # -- update -------------------------------------------------------------------------
    mini_epochs: int = Field(5, gt=0, description="Passes over each rollout. Source: "
                             "IsaacGymEnvs mini_epochs 5.")
    num_minibatches: int = Field(
        2, gt=0, description="Mini-batches per pass. IsaacGymEnvs has (16384 envs x 8 "
        "steps) / minibatch_size 32768 = 4; 2 here, so that a CPU rollout of 16 x 64 "
        "makes mini-batches of 512 (measured: 30% less update time than 4 of 256).",
    )
    learning_rate: float = Field(
        5e-4, gt=0, description="Initial Adam learning rate. Source: ShadowHandPPO.yaml "
        "5e-4 (AllegroHandPPO.yaml: 5e-3); adapted by the KL schedule.",
    )
    lr_schedule: Literal["adaptive", "fixed"] = Field(
        "adaptive", description="'adaptive': KL-adaptive learning rate (IsaacGymEnvs "
        "lr_schedule adaptive, schedule_type standard: updated once per mini-epoch).",
    )
    kl_threshold: float = Field(
        0.016, gt=0, description="Target KL of the adaptive schedule: the rate is divided "
        "by 1.5 above 2x and multiplied by 1.5 below 0.5x. Source: ShadowHandPPO.yaml.",
    )
    min_lr: float = Field(1e-6, gt=0, description="Floor of the adaptive rate (rl_games).")
    max_lr: float = Field(1e-2, gt=0, description="Ceiling of the adaptive rate (rl_games).")
    clip_ratio: float = Field(0.2, gt=0, description="PPO ratio clip. Source: e_clip 0.2.")
    clip_value: bool = Field(True, description="Clip the value update around the rollout "
                             "value by clip_ratio. Source: IsaacGymEnvs clip_value.")
    critic_coef: float = Field(
        4.0, ge=0, description="Weight of the value loss 0.5 (V - R)^2. Source: "
        "IsaacGymEnvs critic_coef 4.",
    )
    entropy_coef: float = Field(
        0.0, ge=0, description="Entropy bonus weight. Source: IsaacGymEnvs entropy_coef 0."
    )
    bounds_loss_coef: float = Field(
        1e-4, ge=0, description="Penalty on action means beyond +-1.1. Source: "
        "IsaacGymEnvs bounds_loss_coef 0.0001 (rl_games soft bound 1.1).",
    )
    max_grad_norm: float = Field(1.0, gt=0, description="Gradient-norm clip. Source: "
                                 "IsaacGymEnvs grad_norm 1.0, truncate_grads.")
    normalize_input: bool = Field(True, description="Running observation normalisation. "
                                  "Source: IsaacGymEnvs normalize_input.")
    obs_clip: float = Field(5.0, gt=0, description="Normalised observations are clipped "
                            "to +-obs_clip (rl_games RunningMeanStd clamps to 5).")
    normalize_value: bool = Field(True, description="Value normalisation by running "
                                  "return statistics. Source: IsaacGymEnvs normalize_value.")
    normalize_advantage: bool = Field(True, description="Standardise advantages over each "
                                      "rollout. Source: IsaacGymEnvs normalize_advantage.")

    # -- demonstrations (train-policy --demos) -------------------------------------------
    bc_coef: float = Field(
        0.5, ge=0, description="Weight of the behaviour-cloning term mean((mu - a_demo)^2) "
        "added to PPO's loss at the first iteration (with --demos; DAPG's lambda_0). 0 "
        "keeps only the pretraining.",
    )
    bc_decay: float = Field(
        0.995, gt=0, le=1, description="The cloning weight is multiplied by this every "
        "iteration (DAPG's lambda_1, 0.95-0.99 there at far larger batches): 0.995 halves "
        "it every 138 iterations.",
    )
    bc_pretrain_epochs: int = Field(
        20, ge=0, description="Passes over the demonstrations fitting the policy's mean "
        "to them before the first rollout (not on --resume).",
    )
    bc_batch_size: int = Field(512, gt=0, description="Demonstration rows per cloning "
                               "mini-batch (pretraining and each PPO mini-batch).")
    bc_pretrain_std: float | None = Field(
        None, gt=0, description="Pull the policy's std towards this while pretraining "
        "(None: leave it at init_std, so PPO explores around the cloned mean).",
    )

    # -- bookkeeping --------------------------------------------------------------------
    games_to_track: int = Field(100, gt=0, description="Finished episodes averaged in the "
                                "logged episode statistics (rl_games games_to_track 100).")
    save_every: int = Field(200, gt=0, description="Iterations between numbered "
                            "checkpoints. Source: IsaacGymEnvs save_frequency 200.")
    save_last_every: int = Field(20, gt=0, description="Iterations between refreshes of "
                                 "checkpoints/last (and the best-so-far check).")
    save_best_after: int = Field(
        20, ge=0, description="Iterations before a best-so-far checkpoint may be kept "
        "(IsaacGymEnvs save_best_after 100 at 131072 samples an iteration).",
    )
    keep_checkpoints: int = Field(5, gt=0, description="Numbered checkpoints kept; older "
                                  "ones are deleted (last and best are always kept).")

    @model_validator(mode="after")
    def _check(self) -> PPOOptions:
        if self.min_log_std >= self.max_log_std:
            raise ValueError("min_log_std must be below max_log_std")
        if not self.min_log_std <= math.log(self.init_std) <= self.max_log_std:
            raise ValueError("log(init_std) must lie between min_log_std and max_log_std")
        if self.min_lr > self.max_lr:
            raise ValueError("min_lr must not exceed max_lr")
        if any(u <= 0 for u in [*self.trunk_units, *self.head_units,
                                *(self.critic_units or [])]):
            raise ValueError("layer sizes must be positive")
        return self
