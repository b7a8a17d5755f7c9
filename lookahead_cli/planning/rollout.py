"""Imagined rollouts: the returns of action sequences in a learned model.

:class:`ImaginedRollout` holds what every model-predictive planner needs to score
candidates (a task, a policy's value, a dynamics model, a horizon, a discount) and
turns a batch of real states into the discounted returns of ``N`` imagined trajectories
each, as one ``[B * N]`` batch (the role of mbrl-lib's
``ModelEnv.evaluate_action_sequences``). Which actions the trajectories take is the
planner's choice, given as an :class:`ActionSource`:

* :class:`PolicySampling` draws ``a_h ~ pi(. | observe(s_h, goal))`` from the planner's
  own generator (Model-Based Lookahead);
* :class:`FixedSequences` replays given ``[B, N, H, A]`` sequences (what a CEM or MPPI
  planner proposes); :meth:`ImaginedRollout.evaluate_action_sequences` wraps it.

For ``h = 1..H``: ``s_{h+1} = f(s_h, a_h)``, ``r_h = task.reward(s_h, a_h, s_{h+1},
goal)``; ``G = sum_h gamma^(h-1) r_h + gamma^H V(observe(s_boot, goal))`` where
``s_boot`` is ``s_{H+1}`` (``"after_horizon"``) or ``s_H`` (``"last_step"``). A NaN
return becomes ``-inf`` so that it is never selected.

Only the horizon is a Python loop; environments and trajectories are tensor dimensions.
All ``N`` copies of a state start equal, so the first policy pass runs on the ``B`` real
states only.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Literal, Protocol

import torch

from ..contracts import DynamicsModel, Policy, Task

Bootstrap = Literal["after_horizon", "last_step", "none"]
Autocast = Literal["none", "bf16"]


def sample_actions(
    dist: torch.distributions.Distribution, generator: torch.Generator, copies: int = 1
) -> torch.Tensor:
    """Samples of ``dist`` (batch ``[B]``) drawn from ``generator``, not the global RNG.

    Args:
        dist: a distribution with batch shape ``[B]`` and event shape ``[A]`` (or a
            ``[B, A]`` batch of scalars, as a plain ``Normal``).
        generator: the random stream.
        copies: samples per row; row ``b * copies + j`` of the result is the ``j``-th
            sample of row ``b``.

    Returns:
        ``[B * copies, A]`` float32 samples.

    Normal and ``Independent(Normal)`` distributions (what Gaussian policies return)
    are sampled as ``loc + scale * eps`` with ``eps`` from ``generator``. Any other
    distribution is sampled under a forked global RNG seeded from ``generator``, which
    is deterministic too and leaves the global RNG untouched.
    """
    base = dist
    while isinstance(base, torch.distributions.Independent):
        base = base.base_dist
    if isinstance(base, torch.distributions.Normal):
        loc = base.loc.float()
        scale = base.scale.float()
        shape = torch.broadcast_shapes(loc.shape, scale.shape)
        if copies == 1:
            eps = torch.randn(shape, generator=generator, device=loc.device)
            return loc + scale * eps
        eps = torch.randn((shape[0], copies, *shape[1:]), generator=generator,
                          device=loc.device)
        out = loc.unsqueeze(1) + scale.unsqueeze(1) * eps
        return out.reshape(shape[0] * copies, *shape[1:])
    device = generator.device
    seed = int(torch.randint(0, 2**62, (1,), generator=generator, device=device).item())
    devices = [device] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        if copies == 1:
            return dist.sample().float()
        draws = dist.sample((copies,)).float()  # [copies, B, A]
        return draws.transpose(0, 1).reshape(-1, *draws.shape[2:])


class ActionSource(Protocol):
    """Where the actions of imagined trajectories come from.

    Attributes:
        uses_policy: whether :meth:`actions` reads the policy's distribution; when
            ``False`` the rollout calls the policy only for the bootstrap value.
    """

    uses_policy: bool

    def actions(self, step: int, dist: torch.distributions.Distribution | None,
                batch: int, copies: int) -> torch.Tensor:
        """Actions in ``[-1, 1]`` of imagined step ``step`` (0-based), ``[batch * copies,
        A]``, row ``b * copies + j`` for trajectory ``j`` of environment ``b``.

        At step 0, ``dist`` (when the policy is used) has batch ``[batch]``, one row per
        real state, and each row is drawn ``copies`` times; at later steps it has batch
        ``[batch * copies]`` and ``copies`` is 1.
        """
        ...


class PolicySampling:
    """Actions drawn from the policy with ``generator``, plus optional Gaussian noise,
    clipped to ``[-1, 1]``.

    Args:
        generator: the planner's random stream (the draws are a function of its state).
        exploration_std: standard deviation of Gaussian noise added to every sampled
            action before clipping (for a Gaussian policy: its standard deviation widened
            to ``sqrt(std^2 + exploration_std^2)``); 0 samples the policy as it is.
        std_scale: factor on each sample's distance from the policy's mean, before the
            noise (for a Gaussian policy: its standard deviation times ``std_scale``);
            1 samples the policy as it is, 0 gives its mean action.
        mean_candidate: whether trajectory 0 of every real state takes the policy's mean
            action at every step (no sample, no noise): the deterministic policy's own
            trajectory is then always one of the candidates.
    """

    uses_policy = True

    def __init__(self, generator: torch.Generator, exploration_std: float = 0.0,
                 std_scale: float = 1.0, mean_candidate: bool = False) -> None:
        if exploration_std < 0:
            raise ValueError(f"exploration_std must be >= 0, got {exploration_std}")
        if std_scale < 0:
            raise ValueError(f"std_scale must be >= 0, got {std_scale}")
        self.generator = generator
        self.exploration_std = float(exploration_std)
        self.std_scale = float(std_scale)
        self.mean_candidate = bool(mean_candidate)

    def actions(self, step: int, dist: torch.distributions.Distribution | None,
                batch: int, copies: int) -> torch.Tensor:
        if dist is None:
            raise ValueError("policy sampling needs the policy's distribution")
        action = sample_actions(dist, self.generator, copies)
        if self.std_scale != 1.0:
            mean = dist.mean.float().repeat_interleave(copies, dim=0)
            action = mean + self.std_scale * (action - mean)
        if self.exploration_std > 0:
            noise = torch.randn(action.shape, generator=self.generator, device=action.device)
            action = action + self.exploration_std * noise
        if self.mean_candidate:
            # row b * N of every step is trajectory 0 of state b: at step 0 the dist has
            # one row per state, later one per trajectory (every N-th is trajectory 0)
            n = copies if step == 0 else action.shape[0] // batch
            mean = dist.mean.float()
            action.view(batch, n, -1)[:, 0] = mean if step == 0 else mean.view(batch, n, -1)[:, 0]
        return action.clamp_(-1.0, 1.0)


class FixedSequences:
    """Given action sequences, clipped to ``[-1, 1]``.

    Args:
        sequences: ``[B, N, H, A]`` actions (trajectory ``j`` of environment ``b`` takes
            ``sequences[b, j, h]`` at step ``h``).
    """

    uses_policy = False

    def __init__(self, sequences: torch.Tensor) -> None:
        if sequences.ndim != 4:
            raise ValueError(f"action sequences must be [B, N, H, A], got "
                             f"{list(sequences.shape)}")
        self.sequences = sequences

    def actions(self, step: int, dist: torch.distributions.Distribution | None,
                batch: int, copies: int) -> torch.Tensor:
        seq = self.sequences
        return seq[:, :, step].reshape(seq.shape[0] * seq.shape[1], -1).float().clamp(-1.0, 1.0)


@dataclass
class RolloutResult:
    """The imagined trajectories of one batch of real states.

    Attributes:
        returns: ``[B, N]`` discounted returns ``G`` (float32; NaN made ``-inf``).
        steps: the actions of each imagined step, ``H`` tensors of ``[B * N, A]``.
        rewards: ``[B, N, H]`` each imagined step's reward, undiscounted (float32).
        final_state: ``[B * N, S]`` the imagined state after the last step.
        states: the imagined state after each step, ``H`` tensors of ``[B * N, S]``
            (the last is ``final_state``), when the rollout was asked to keep them;
            otherwise empty.
    """

    returns: torch.Tensor
    steps: tuple[torch.Tensor, ...]
    rewards: torch.Tensor
    final_state: torch.Tensor
    states: tuple[torch.Tensor, ...] = ()

    @property
    def first_actions(self) -> torch.Tensor:
        """``[B, N, A]``: the first action of every trajectory."""
        return self.steps[0].view(*self.returns.shape, -1)

    @property
    def sequences(self) -> torch.Tensor:
        """``[B, N, H, A]``: every trajectory's actions (a new tensor)."""
        return torch.stack(self.steps, dim=1).view(*self.returns.shape, len(self.steps), -1)


class ImaginedRollout:
    """Scores imagined trajectories of a task in a dynamics model, bootstrapped on a
    policy's value.

    Args:
        task: the task (observation and reward functions).
        policy: gives ``pi(a|obs)`` and ``V(obs)`` through ``distribution_and_value``;
            ``None`` for a rollout that never asks (given action sequences, no
            bootstrap).
        dynamics: the deterministic model ``f(s, a)``.
        horizon: ``H``, imagined steps per trajectory (>= 1).
        gamma: discount of the imagined rewards and of the bootstrap value.
        bootstrap: ``"after_horizon"`` (``V(s_{H+1})``), ``"last_step"`` (``V(s_H)``) or
            ``"none"`` (the imagined rewards alone: plain random-shooting MPC, for a
            policy whose value is not trained).
        autocast: ``"bf16"`` runs the networks under bfloat16 autocast; rewards, returns
            and the imagined states stay float32.
        device: where the rollout computes.

    Raises:
        ValueError: a horizon below 1, an unknown bootstrap or autocast mode, or a
            bootstrap without a policy.
    """

    def __init__(
        self,
        task: Task,
        policy: Policy | None,
        dynamics: DynamicsModel,
        *,
        horizon: int,
        gamma: float,
        bootstrap: Bootstrap,
        autocast: Autocast,
        device: torch.device,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"need H >= 1; got H={horizon}")
        if bootstrap not in ("after_horizon", "last_step", "none"):
            raise ValueError(f"unknown bootstrap {bootstrap!r}")
        if autocast not in ("none", "bf16"):
            raise ValueError(f"unknown autocast {autocast!r}")
        if policy is None and bootstrap != "none":
            raise ValueError(f"bootstrap {bootstrap!r} needs a policy's value")
        self.task = task
        self.policy = policy
        self.dynamics = dynamics
        self.horizon = int(horizon)
        self.gamma = float(gamma)
        self.bootstrap = bootstrap
        self.autocast = autocast
        self.device = torch.device(device)

    @property
    def _policy(self) -> Policy:
        """The policy (only asked for where :meth:`evaluate` checked there is one)."""
        if self.policy is None:
            raise ValueError("this rollout has no policy")
        return self.policy

    def _scope(self) -> contextlib.AbstractContextManager:
        """bf16 autocast around a whole rollout, so that each weight is cast once per
        call (autocast's cast cache; it works under ``no_grad``, which is why rollouts
        run under ``no_grad`` rather than ``inference_mode``)."""
        if self.autocast == "bf16":
            return torch.autocast(device_type=self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def _fp32(self) -> contextlib.AbstractContextManager:
        """Task mathematics and sampling: float32 even inside the bf16 scope."""
        if self.autocast == "bf16":
            return torch.autocast(device_type=self.device.type, enabled=False)
        return contextlib.nullcontext()

    @torch.no_grad()
    def evaluate(self, state: torch.Tensor, goal: torch.Tensor, copies: int,
                 source: ActionSource, keep_states: bool = False) -> RolloutResult:
        """Imagine ``copies`` trajectories from each real state.

        Args:
            state: ``[B, S]`` real states (float32, on the rollout's device).
            goal: ``[B, G]`` goals.
            copies: ``N``, trajectories per real state (>= 1).
            source: the trajectories' actions.
            keep_states: also return every imagined state (``RolloutResult.states``).

        Returns:
            The returns ``[B, N]`` and the actions of every step.
        """
        if copies < 1:
            raise ValueError(f"need N >= 1; got N={copies}")
        if source.uses_policy and self.policy is None:
            raise ValueError("these actions are sampled from a policy; the rollout has none")
        with self._scope():
            return self._evaluate(state, goal, copies, source, keep_states)

    def evaluate_action_sequences(self, state: torch.Tensor, goal: torch.Tensor,
                                  sequences: torch.Tensor) -> torch.Tensor:
        """Returns ``[B, N]`` of given action sequences ``[B, N, H, A]`` from ``state``
        ``[B, S]`` under ``goal`` ``[B, G]`` (``H`` must be the rollout's horizon).

        Raises:
            ValueError: sequences of another batch or horizon.
        """
        return self.roll_action_sequences(state, goal, sequences).returns

    def roll_action_sequences(self, state: torch.Tensor, goal: torch.Tensor,
                              sequences: torch.Tensor, keep_states: bool = False
                              ) -> RolloutResult:
        """:meth:`evaluate_action_sequences` with everything the rollout computed (the
        per-step rewards and final states too; every imagined state with
        ``keep_states``).

        Raises:
            ValueError: sequences of another batch or horizon.
        """
        if sequences.ndim != 4 or sequences.shape[0] != state.shape[0] \
                or sequences.shape[2] != self.horizon:
            raise ValueError(f"action sequences must be [{state.shape[0]}, N, "
                             f"{self.horizon}, A], got {list(sequences.shape)}")
        return self.evaluate(state, goal, sequences.shape[1], FixedSequences(sequences),
                             keep_states)

    def _evaluate(self, state: torch.Tensor, goal: torch.Tensor, n: int,
                  source: ActionSource, keep_states: bool) -> RolloutResult:
        task, horizon = self.task, self.horizon
        batch = state.shape[0]
        last_step = self.bootstrap == "last_step"
        # Trajectory j of environment b is row b * N + j of every [B * N] tensor. All N
        # copies start from the same state, so the first policy pass runs on the B real
        # states only (its distribution is sampled N times per state).
        dist: torch.distributions.Distribution | None = None
        value: torch.Tensor | None = None
        if source.uses_policy or (last_step and horizon == 1):
            with self._fp32():
                obs = task.observe(state, goal)
            dist, value = self._policy.distribution_and_value(obs)
        s = state.repeat_interleave(n, dim=0)
        g = goal.repeat_interleave(n, dim=0)
        returns = torch.zeros(batch * n, device=self.device)
        discount = 1.0
        steps: list[torch.Tensor] = []
        boot_value: torch.Tensor | None = None
        rewards: list[torch.Tensor] = []
        states: list[torch.Tensor] = []
        for h in range(horizon):
            boot_here = last_step and h == horizon - 1
            if h > 0 and (source.uses_policy or boot_here):
                with self._fp32():
                    obs = task.observe(s, g)
                dist, value = self._policy.distribution_and_value(obs)
            if boot_here and value is not None:
                boot_value = value.float().reshape(-1)
                if h == 0:
                    boot_value = boot_value.repeat_interleave(n)
            with self._fp32():
                action = source.actions(h, dist, batch, n if h == 0 else 1)
            s_next = self.dynamics.predict(s, action).float()
            with self._fp32():
                reward = task.reward(s, action, s_next, g).float().reshape(-1)
            returns += discount * reward
            rewards.append(reward)
            discount *= self.gamma
            steps.append(action)
            if keep_states:
                states.append(s_next)
            s = s_next
        if boot_value is None and self.bootstrap != "none":
            with self._fp32():
                obs = task.observe(s, g)
            _, value = self._policy.distribution_and_value(obs)
            boot_value = value.float().reshape(-1)
        if boot_value is not None:
            returns += discount * boot_value  # discount == gamma ** H here
        returns = torch.nan_to_num(returns, nan=-torch.inf).view(batch, n)
        per_step = torch.stack(rewards, dim=1).view(batch, n, horizon)
        return RolloutResult(returns, tuple(steps), per_step, s, tuple(states))
