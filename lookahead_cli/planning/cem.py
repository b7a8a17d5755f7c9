"""A cross-entropy planner over open-loop action sequences (receding horizon).

Where the Model-Based Lookahead planner samples its candidates from the policy, this one
searches action space itself (the cross-entropy method of Rubinstein 1999 as MPC, after
PETS, Chua et al. 2018, and mbrl-lib's ``CEMOptimizer``): every ``replan_every`` control
steps, for each real state, ``population`` sequences of ``knots`` actions, each held for
``horizon / knots`` steps, are drawn from a Gaussian about the current plan, scored by
:meth:`~.rollout.ImaginedRollout.evaluate_action_sequences` in the dynamics model (the
task's discounted reward, optionally bootstrapped on the policy's value), and the
Gaussian is refitted to the ``elites`` best, ``iterations`` times (ranked by return, or
by their best single step, ``score="best_step"``, or by the geometry of the whole
trajectory, ``score="reach"``: the closest approach to the goal before any fall, plus
``position_weight`` per metre of the farthest the object strays, plus one for a fall,
the cost of ``examples/benchmarks/oracle_reach.py``, for a task that declares
:class:`~lookahead_cli.contracts.GoalGeometry`). The best sequence
found is the plan; the planner returns its actions one control step at a time until the
next replan, and the next search starts from the plan's remainder (warm start).

The first search of an episode starts from the policy's mean action (``init="policy"``:
the policy proposes, the search improves), from the state's ``prev_action`` held over
the horizon (``init="last_action"``: at an episode's start the simulator puts there the
action that holds the reset pose, so the search starts from keeping still) or from zero
(``init="zero"``: the middle of every action's range). Through the ``oracle`` dynamics plugin (the
simulator itself) this is a teacher that needs no trained policy (docs/training.md,
*Learning from a teacher*).

The plan is kept per batch row; rows are planned together, so every row replans at the
same call. :meth:`CEMPlanner.reset` forgets the plan (call it between episodes: a row's
new episode otherwise starts from the old plan's remainder for up to
``replan_every - 1`` steps, and its next search from that plan).
"""

from __future__ import annotations

import math

import torch

from ..contracts import DynamicsModel, GoalGeometry, Planner, Policy, Task
from .rollout import Bootstrap, ImaginedRollout, RolloutResult


class CEMPlanner(Planner):
    """Receding-horizon cross-entropy search over held-knot action sequences.

    Args:
        task: the task (reward, observation).
        policy: the guiding policy (its mean action starts a search with
            ``init="policy"``; its value bootstraps with a bootstrap other than
            ``"none"``); ``None`` where neither is asked for (a search with no policy).
        dynamics: the model the sequences are scored in.
        horizon: imagined control steps per sequence (a multiple of ``knots``).
        knots: actions per sequence, each held ``horizon // knots`` steps.
        population: sequences per real state and iteration.
        elites: best sequences the Gaussian is refitted to (1 <= elites <= population).
        iterations: refits per search (>= 1).
        init_std: the Gaussian's standard deviation at each search's start.
        min_std: the smallest standard deviation a refit may leave.
        smoothing: weight of the previous mean and std in each refit (0: the elites'
            alone).
        replan_every: control steps between searches (1 <= replan_every <= horizon).
        init: the first search's centre: ``"policy"`` (the policy's mean action),
            ``"last_action"`` (the state's ``prev_action``) or ``"zero"``.
        gamma: discount of the imagined rewards (and of the bootstrap value).
        bootstrap: as :class:`~.rollout.ImaginedRollout` (``"none"``: rewards alone).
        device: where the planner computes.
        seed: seed of the planner's own random generator.
        score: how a sequence is ranked: ``"return"`` (its discounted return) or
            ``"best_step"`` (its largest single-step reward: for a reward that peaks at
            the goal, its closest approach; sequences whose final state has fallen rank
            below all others) or ``"reach"`` (minus the trajectory's cost: its closest
            approach (rad) to the goal before any fall, pi if it falls at once, plus
            ``position_weight`` times the farthest (m) the object strays, plus 1 if it
            falls at any step; the task must be a :class:`GoalGeometry`).
        position_weight: cost (rad) per metre of stray under ``score="reach"``.

    Raises:
        ValueError: sizes out of range, or a policy asked for without one (the plugin
            validates user options first).
    """

    def __init__(self, task: Task, policy: Policy | None, dynamics: DynamicsModel, *,
                 horizon: int, knots: int, population: int, elites: int, iterations: int,
                 init_std: float, min_std: float, smoothing: float, replan_every: int,
                 init: str, gamma: float, bootstrap: Bootstrap, device: torch.device,
                 seed: int, score: str = "return", position_weight: float = 3.0) -> None:
        if knots < 1 or horizon < knots or horizon % knots:
            raise ValueError(f"need horizon a multiple of knots >= 1; got horizon={horizon} "
                             f"knots={knots}")
        if not 1 <= elites <= population or iterations < 1:
            raise ValueError(f"need 1 <= elites <= population and iterations >= 1; got "
                             f"elites={elites} population={population} iterations={iterations}")
        if not 1 <= replan_every <= horizon:
            raise ValueError(f"need 1 <= replan_every <= horizon; got {replan_every}")
        if init not in ("policy", "zero", "last_action"):
            raise ValueError(f"unknown init {init!r}")
        if policy is None and init == "policy":
            raise ValueError("init 'policy' needs a policy")
        if init == "last_action" and not task.layout.has("prev_action"):
            raise ValueError("init 'last_action' needs a prev_action component in the state")
        if score not in ("return", "best_step", "reach"):
            raise ValueError(f"unknown score {score!r}")
        if score == "reach" and not isinstance(task, GoalGeometry):
            raise ValueError("score 'reach' needs a task with rotation_distance and "
                             "goal_distance (GoalGeometry)")
        self.task = task
        self.policy = policy
        self.action_size = int(dynamics.action_size)
        self.horizon, self.knots = int(horizon), int(knots)
        self.hold = self.horizon // self.knots
        self.population, self.elites = int(population), int(elites)
        self.iterations = int(iterations)
        self.init_std, self.min_std = float(init_std), float(min_std)
        self.smoothing = float(smoothing)
        self.replan_every = int(replan_every)
        self.init = init
        self.scoring = score
        self.position_weight = float(position_weight)
        self.device = torch.device(device)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(seed))
        self.rollout = ImaginedRollout(task, policy, dynamics, horizon=self.horizon,
                                       gamma=float(gamma), bootstrap=bootstrap,
                                       autocast="none", device=self.device)
        self._plan: torch.Tensor | None = None  # [B, K, A], the current best knots
        self._step = 0  # control steps since the last search

    def reset(self) -> None:
        """Forget the plan: the next call searches afresh from ``init``."""
        self._plan = None
        self._step = 0

    def _centre(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Each search's starting mean ``[B, K, A]``: the plan's remainder shifted by
        the steps executed (its last knot repeated), or ``init`` without a plan."""
        batch, size = state.shape[0], self.action_size
        if self._plan is not None and self._plan.shape[0] == batch:
            shift = min(self.knots, self._step // self.hold)
            if shift == 0:
                return self._plan.clone()
            tail = self._plan[:, -1:].expand(batch, shift, size)
            return torch.cat([self._plan[:, shift:], tail], dim=1)
        if self.init == "zero":
            return torch.zeros(batch, self.knots, size, device=self.device)
        if self.init == "last_action":  # hold the command that led here
            last = state[:, self.task.layout.slice("prev_action")].float().clamp(-1.0, 1.0)
            return last[:, None].expand(batch, self.knots, size).clone()
        if self.policy is None:  # refused in __init__; kept for the type checker
            raise ValueError("init 'policy' needs a policy")
        dist, _ = self.policy.distribution_and_value(self.task.observe(state, goal))
        return dist.mean.float().clamp(-1.0, 1.0)[:, None].expand(batch, self.knots, size).clone()

    @torch.no_grad()
    def search(self, state: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One cross-entropy search from ``state`` ``[B, S]`` under ``goal``: the best
        knots found ``[B, K, A]`` and their returns ``[B]``."""
        mean = self._centre(state, goal)
        std = torch.full_like(mean, self.init_std)
        best = mean.clone()
        best_return = torch.full((state.shape[0],), -torch.inf, device=self.device)
        rows = torch.arange(state.shape[0], device=self.device)
        for _ in range(self.iterations):
            noise = torch.randn((state.shape[0], self.population, *mean.shape[1:]),
                                generator=self.generator, device=self.device)
            knots = (mean[:, None] + std[:, None] * noise).clamp(-1.0, 1.0)
            knots[:, 0] = mean.clamp(-1.0, 1.0)  # the current mean is always a candidate
            sequences = knots.repeat_interleave(self.hold, dim=2)  # [B, P, H, A]
            result = self.rollout.roll_action_sequences(state, goal, sequences,
                                                        keep_states=self.scoring == "reach")
            returns = self.score(result, goal)
            top = torch.topk(returns, self.elites, dim=1, sorted=True)
            better = top.values[:, 0] > best_return
            best = torch.where(better[:, None, None], knots[rows, top.indices[:, 0]], best)
            best_return = torch.maximum(best_return, top.values[:, 0])
            elite = knots[rows[:, None], top.indices]  # [B, E, K, A]
            w = self.smoothing
            mean = w * mean + (1.0 - w) * elite.mean(dim=1)
            std = (w * std + (1.0 - w) * elite.std(dim=1, unbiased=False)).clamp_min(self.min_std)
        return best, best_return

    def score(self, result: RolloutResult, goal: torch.Tensor) -> torch.Tensor:
        """Each sequence's score ``[B, P]`` (higher is better) under ``goal`` ``[B, G]``:
        its return; with ``score="best_step"`` its largest single-step reward, every
        sequence whose final imagined state has fallen ranked below every one that has
        not; with ``score="reach"`` minus its cost (:meth:`reach_cost`)."""
        if self.scoring == "return":
            return result.returns
        if self.scoring == "reach":
            return -self.reach_cost(result, goal)
        best = result.rewards.max(dim=2).values
        fallen = self.task.fallen(result.final_state).view(best.shape)
        finite = torch.where(torch.isfinite(best), best, torch.zeros_like(best))
        spread = finite.amax(dim=1, keepdim=True) - finite.amin(dim=1, keepdim=True) + 1.0
        return torch.nan_to_num(best, nan=-torch.inf) - fallen.float() * spread

    def reach_cost(self, result: RolloutResult, goal: torch.Tensor) -> torch.Tensor:
        """``[B, P]``: the closest approach (rad) to ``goal`` over the imagined states
        before the first fall (pi when the first state has fallen), plus
        ``position_weight`` times the farthest (m) the object strays at any step, plus
        1 when it falls at any step; NaN states cost infinity."""
        batch, population = result.returns.shape
        states = torch.stack(result.states, dim=1)  # [B * P, H, S]
        flat = states.reshape(-1, states.shape[-1])
        g = goal.repeat_interleave(population, dim=0)
        g = g.repeat_interleave(states.shape[1], dim=0)
        task: GoalGeometry = self.task  # checked in __init__
        dist = task.rotation_distance(flat, g).view(states.shape[:2])
        stray = task.goal_distance(flat).view(states.shape[:2])
        fallen = self.task.fallen(flat).view(states.shape[:2])
        alive = torch.cumprod((~fallen).to(dist.dtype), dim=1).bool()
        closest = torch.where(alive, dist, torch.full_like(dist, math.inf)).amin(dim=1)
        closest = torch.where(torch.isfinite(closest), closest, torch.full_like(closest, math.pi))
        cost = closest + self.position_weight * stray.amax(dim=1) + fallen.any(dim=1).float()
        return torch.nan_to_num(cost, nan=math.inf).view(batch, population)

    def plan(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Actions ``[B, A]`` in ``[-1, 1]``: the current plan's action for this step,
        after a new search every ``replan_every`` steps."""
        state = torch.as_tensor(state, dtype=torch.float32, device=self.device)
        goal = torch.as_tensor(goal, dtype=torch.float32, device=self.device)
        stale = self._plan is None or self._plan.shape[0] != state.shape[0]
        if stale or self._step >= self.replan_every:
            self._plan, _ = self.search(state, goal)
            self._step = 0
        action = self._plan[:, min(self._step // self.hold, self.knots - 1)]
        self._step += 1
        return action.clone()
