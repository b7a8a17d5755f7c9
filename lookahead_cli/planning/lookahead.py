"""Model-Based Lookahead (Hong et al. 2019; the paper's PPO-MPC) as one tensor program.

For every real state ``s_t`` of a batch of ``B`` environments the planner imagines
``N`` trajectories at once, as one ``[B * N]`` batch:

1. ``s_1 = s_t`` (``N`` copies per environment);
2. for ``h = 1..H``: ``a_h ~ pi(. | observe(s_h, goal))``, clipped to ``[-1, 1]``;
   ``s_{h+1} = f(s_h, a_h)``; ``r_h = task.reward(s_h, a_h, s_{h+1}, goal)``;
3. ``G = sum_h gamma^(h-1) r_h + gamma^H V(observe(s_boot, goal))``, where the
   bootstrap state ``s_boot`` is ``s_{H+1}`` (``"after_horizon"``, the original method)
   or ``s_H`` (``"last_step"``, the paper's equation as printed);
4. the ``E`` trajectories with the largest ``G`` per environment are the elites; the
   action is the mean of their first actions.

Only the horizon is a Python loop; environments and trajectories are tensor dimensions.
The first policy pass runs on the ``B`` real states (the ``N`` copies of a state are
identical) and is sampled ``N`` times per state: ``H - 1`` policy passes over ``B * N``
rows plus one over ``B``, and one more for the after-horizon bootstrap value.
Sampling uses the planner's own :class:`torch.Generator`, so the actions are a function
of the seed and the inputs only.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Literal, cast

import torch

from ..contracts import DynamicsModel, Planner, Policy, Task

Bootstrap = Literal["after_horizon", "last_step"]
Autocast = Literal["none", "bf16"]


@dataclass
class PlanDetails:
    """Everything one planning call computed (for tests, diagnostics and benchmarks).

    Attributes:
        action: ``[B, A]`` the chosen actions (mean of the elites' first actions).
        returns: ``[B, N]`` the imagined discounted returns ``G`` (float32).
        first_actions: ``[B, N, A]`` the clipped first action of every trajectory.
        elites: ``[B, E]`` indices (into ``N``) of the elite trajectories, best first.
    """

    action: torch.Tensor
    returns: torch.Tensor
    first_actions: torch.Tensor
    elites: torch.Tensor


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


class LookaheadPlanner(Planner):
    """The Model-Based Lookahead planner over any task, policy and dynamics model.

    Args:
        task: the task (observation and reward functions).
        policy: gives ``pi(a|obs)`` and ``V(obs)`` through ``distribution_and_value``.
        dynamics: the deterministic model ``f(s, a)``.
        horizon: ``H``, imagined steps per trajectory (>= 1).
        trajectories: ``N``, imagined trajectories per real state (>= 1).
        elites: ``E``, trajectories averaged for the action (1 <= E <= N).
        gamma: discount of the imagined rewards and of the bootstrap value.
        bootstrap: ``"after_horizon"`` (``V(s_{H+1})``) or ``"last_step"`` (``V(s_H)``).
        autocast: ``"bf16"`` runs the networks under bfloat16 autocast; rewards, returns
            and the imagined states stay float32.
        device: where the planner computes.
        seed: seed of the planner's own random generator.

    Raises:
        ValueError: for sizes out of range (the plugin validates user options first).
    """

    def __init__(
        self,
        task: Task,
        policy: Policy,
        dynamics: DynamicsModel,
        *,
        horizon: int,
        trajectories: int,
        elites: int,
        gamma: float,
        bootstrap: Bootstrap,
        autocast: Autocast,
        device: torch.device,
        seed: int,
    ) -> None:
        if horizon < 1 or trajectories < 1 or not 1 <= elites <= trajectories:
            raise ValueError(
                f"need H >= 1 and 1 <= E <= N; got H={horizon} N={trajectories} E={elites}"
            )
        if bootstrap not in ("after_horizon", "last_step"):
            raise ValueError(f"unknown bootstrap {bootstrap!r}")
        if autocast not in ("none", "bf16"):
            raise ValueError(f"unknown autocast {autocast!r}")
        self.task = task
        self.policy = policy
        self.dynamics = dynamics
        self.horizon = int(horizon)
        self.trajectories = int(trajectories)
        self.elites = int(elites)
        self.gamma = float(gamma)
        self.bootstrap = bootstrap
        self.autocast = autocast
        self.device = torch.device(device)
        self.seed = int(seed)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(self.seed)

    def _scope(self) -> contextlib.AbstractContextManager:
        """bf16 autocast around a whole planning call, so that each weight is cast once
        per call (autocast's cast cache; it works under ``no_grad``, which is why
        planning runs under ``no_grad`` rather than ``inference_mode``)."""
        if self.autocast == "bf16":
            return torch.autocast(device_type=self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def _fp32(self) -> contextlib.AbstractContextManager:
        """Task mathematics and sampling: float32 even inside the bf16 scope."""
        if self.autocast == "bf16":
            return torch.autocast(device_type=self.device.type, enabled=False)
        return contextlib.nullcontext()

    @torch.no_grad()
    def plan_details(self, state: torch.Tensor, goal: torch.Tensor) -> PlanDetails:
        """Plan for a batch of states and return the intermediate results too.

        Args:
            state: ``[B, S]`` real states.
            goal: ``[B, G]`` goals.

        Returns:
            The chosen actions with the returns, first actions and elite indices.
        """
        state = torch.as_tensor(state, dtype=torch.float32, device=self.device)
        goal = torch.as_tensor(goal, dtype=torch.float32, device=self.device)
        with self._scope():
            returns, first_actions = self._rollouts(state, goal)
        elites = torch.topk(returns, self.elites, dim=1, sorted=True).indices
        picked = torch.gather(
            first_actions, 1, elites.unsqueeze(-1).expand(-1, -1, first_actions.shape[-1])
        )
        return PlanDetails(picked.mean(dim=1), returns, first_actions, elites)

    def _rollouts(self, state: torch.Tensor, goal: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns ``[B, N]`` and first actions ``[B, N, A]`` of the imagined trajectories."""
        task, n, horizon = self.task, self.trajectories, self.horizon
        batch = state.shape[0]
        # Trajectory j of environment b is row b * N + j of every [B * N] tensor. All N
        # copies start from the same state, so the first policy pass runs on the B real
        # states only and its distribution is sampled N times per state.
        with self._fp32():
            obs = task.observe(state, goal)
        dist, value = self.policy.distribution_and_value(obs)
        s = state.repeat_interleave(n, dim=0)
        g = goal.repeat_interleave(n, dim=0)
        returns = torch.zeros(batch * n, device=self.device)
        discount = 1.0
        first: torch.Tensor | None = None
        boot_value: torch.Tensor | None = None
        for h in range(horizon):
            if h > 0:
                with self._fp32():
                    obs = task.observe(s, g)
                dist, value = self.policy.distribution_and_value(obs)
            if h == horizon - 1 and self.bootstrap == "last_step":
                boot_value = value.float().reshape(-1)
                if h == 0:
                    boot_value = boot_value.repeat_interleave(n)
            with self._fp32():
                action = sample_actions(dist, self.generator, n if h == 0 else 1)
                action = action.clamp_(-1.0, 1.0)
            s_next = self.dynamics.predict(s, action).float()
            with self._fp32():
                returns += discount * task.reward(s, action, s_next, g).float().reshape(-1)
            discount *= self.gamma
            if first is None:
                first = action
            s = s_next
        if boot_value is None:
            with self._fp32():
                obs = task.observe(s, g)
            _, value = self.policy.distribution_and_value(obs)
            boot_value = value.float().reshape(-1)
        returns += discount * boot_value  # discount == gamma ** H here
        returns = torch.nan_to_num(returns, nan=-torch.inf).view(batch, n)
        return returns, cast(torch.Tensor, first).view(batch, n, -1)

    def plan(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Actions ``[B, A]`` in ``[-1, 1]`` for states ``[B, S]`` under goals ``[B, G]``."""
        return self.plan_details(state, goal).action

    def reseed(self, seed: int) -> None:
        """Restart the planner's random stream from ``seed``."""
        self.seed = int(seed)
        self.generator.manual_seed(self.seed)
