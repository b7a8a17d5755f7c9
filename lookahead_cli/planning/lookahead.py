"""Model-Based Lookahead (Hong et al. 2019; the paper's PPO-MPC).

For every real state ``s_t`` of a batch of ``B`` environments the planner imagines
``N`` policy-guided trajectories of ``H`` model steps (:class:`~.rollout.ImaginedRollout`
with :class:`~.rollout.PolicySampling`: ``a_h ~ pi(. | observe(s_h, goal))``, clipped to
``[-1, 1]``), scores them by their discounted return bootstrapped on ``V``, and returns
the mean first action of the ``E`` best (:func:`~.selection.elite_mean`; or, with
``selection="softmax"``, the mean of all N weighted by their returns,
:func:`~.selection.softmax_mean`). Another
planner (CEM, MPPI) reuses the rollout with its own action source and selection rule.

Sampling uses the planner's own :class:`torch.Generator`, so the actions are a function
of the seed and the inputs only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import torch

from ..contracts import DynamicsModel, Planner, Policy, Task
from .rollout import Autocast, Bootstrap, ImaginedRollout, PolicySampling
from .selection import elite_mean, softmax_mean

#: How the planner turns scored trajectories into one action.
SelectionRule = Literal["elites", "softmax"]


@dataclass
class PlanDetails:
    """Everything one planning call computed (for tests, diagnostics and benchmarks).

    Attributes:
        action: ``[B, A]`` the chosen actions (mean of the elites' first actions, or
            the return-weighted mean of all first actions).
        returns: ``[B, N]`` the imagined discounted returns ``G`` (float32).
        first_actions: ``[B, N, A]`` the clipped first action of every trajectory.
        elites: ``[B, E]`` indices (into ``N``) of the elite trajectories, best first
            (with softmax selection: the ``E`` of largest weight).
    """

    action: torch.Tensor
    returns: torch.Tensor
    first_actions: torch.Tensor
    elites: torch.Tensor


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
        bootstrap: ``"after_horizon"`` (``V(s_{H+1})``), ``"last_step"`` (``V(s_H)``) or
            ``"none"`` (rewards alone).
        autocast: ``"bf16"`` runs the networks under bfloat16 autocast; rewards, returns
            and the imagined states stay float32.
        device: where the planner computes.
        seed: seed of the planner's own random generator.
        exploration_std: Gaussian noise added to the policy's sampled actions in
            imagined trajectories (0: the policy's own distribution, the paper's).
        std_scale: factor on the spread of the policy's samples about its mean in
            imagined trajectories (1: the policy's own distribution, the paper's).
        mean_candidate: whether one trajectory per state follows the policy's mean
            action throughout (the deterministic policy's own choice as a candidate).
        selection: ``"elites"`` (the mean first action of the E best, the paper's) or
            ``"softmax"`` (all N first actions weighted by ``softmax(z / temperature)``,
            ``z`` the return in standard deviations of the state's N returns).
        temperature: the softmax selection's temperature (> 0).

    Raises:
        ValueError: for sizes out of range or an unknown mode (the plugin validates
            user options first).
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
        exploration_std: float = 0.0,
        std_scale: float = 1.0,
        mean_candidate: bool = False,
        selection: SelectionRule = "elites",
        temperature: float = 1.0,
    ) -> None:
        if horizon < 1 or trajectories < 1 or not 1 <= elites <= trajectories:
            raise ValueError(
                f"need H >= 1 and 1 <= E <= N; got H={horizon} N={trajectories} E={elites}"
            )
        if selection not in get_args(SelectionRule):
            raise ValueError(f"unknown selection {selection!r}")
        if not temperature > 0:
            raise ValueError(f"need temperature > 0; got {temperature}")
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
        self.selection = selection
        self.temperature = float(temperature)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(self.seed)
        #: The imagined-rollout evaluator the planner scores its trajectories with.
        self.rollout = ImaginedRollout(task, policy, dynamics, horizon=self.horizon,
                                       gamma=self.gamma, bootstrap=bootstrap,
                                       autocast=autocast, device=self.device)
        self._sampling = PolicySampling(self.generator, exploration_std, std_scale,
                                        mean_candidate)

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
        result = self.rollout.evaluate(state, goal, self.trajectories, self._sampling)
        first_actions = result.first_actions
        if self.selection == "softmax":
            chosen = softmax_mean(result.returns, first_actions, self.temperature,
                                  report=self.elites)
        else:
            chosen = elite_mean(result.returns, first_actions, self.elites)
        return PlanDetails(chosen.action, result.returns, first_actions, chosen.elites)

    def plan(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Actions ``[B, A]`` in ``[-1, 1]`` for states ``[B, S]`` under goals ``[B, G]``."""
        return self.plan_details(state, goal).action

    def reseed(self, seed: int) -> None:
        """Restart the planner's random stream from ``seed``."""
        self.seed = int(seed)
        self.generator.manual_seed(self.seed)
