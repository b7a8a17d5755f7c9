"""The built-in planner plugins: ``lookahead`` (:class:`LookaheadPlanner`, the paper's
PPO-MPC) and ``cem`` (:class:`~.cem.CEMPlanner`), their options and factories."""

from __future__ import annotations

from typing import Literal, TypeVar

import torch
from pydantic import BaseModel, Field, ValidationError, ValidationInfo, field_validator

from ..config import Options, format_validation_error
from ..contracts import Discounted, DynamicsModel, GoalGeometry, PlannerPlugin, Policy, Task
from ..errors import UserError
from .cem import CEMPlanner
from .lookahead import LookaheadPlanner, SelectionRule

#: A planner's options class.
OptionsT = TypeVar("OptionsT", bound=Options)

#: PPO's discount in IsaacGymEnvs' ShadowHand PPO config (``gamma: 0.99``).
PPO_GAMMA = 0.99


class LookaheadOptions(Options):
    """Options of the Model-Based Lookahead planner (paper settings as defaults)."""

    horizon: int = Field(2, ge=1, description="H: imagined model steps per trajectory "
                         "(paper: 2; Hong et al. 2019 report 5 and 20 alike).")
    trajectories: int = Field(1024, ge=1, description="N: imagined trajectories per real "
                              "state (paper: 1024).")
    elites: int = Field(2, ge=1, description="E: best trajectories whose first actions are "
                        "averaged (paper: 2); at most N.")
    gamma: float | None = Field(
        None, ge=0.0, le=1.0,
        description="Discount of imagined rewards and of the bootstrap value. Default: the "
        "policy's own discount when it declares one (a `gamma` property), else 0.99, PPO's gamma "
        "in IsaacGymEnvs (the value function was trained with it).",
    )
    bootstrap: Literal["after_horizon", "last_step", "none"] = Field(
        "after_horizon",
        description="State the value bootstraps on: after_horizon = V(s_{H+1}), the state "
        "after the H imagined steps (Hong et al. 2019; no reward counted twice); "
        "last_step = V(s_H), as the paper's equation is printed; none = no value, the "
        "imagined rewards alone (random-shooting MPC: a teacher whose policy only "
        "proposes actions).",
    )
    exploration_std: float = Field(
        0.0, ge=0.0, description="Standard deviation of Gaussian noise added to every "
        "action the policy samples in the imagined trajectories, before clipping to "
        "[-1, 1] (0: the policy's own distribution, as in the paper). A trained policy's "
        "std shrinks (about 0.2 after 4 M samples), so its N trajectories barely differ; "
        "a planner with a perfect model (the oracle) needs this to find better actions.",
    )
    std_scale: float = Field(
        1.0, ge=0.0, description="Factor on the spread of the policy's samples about its "
        "mean action in the imagined trajectories (for a Gaussian policy: its standard "
        "deviation times this), applied before exploration_std. 1: the policy's own "
        "distribution, as in the paper; 0: every trajectory starts with the mean action "
        "(the planner then adds nothing to the deterministic policy but the choice among "
        "identical candidates).",
    )
    mean_candidate: bool = Field(
        False, description="Make trajectory 0 of every state follow the policy's mean "
        "action at every imagined step (no sample, no noise), so that the deterministic "
        "policy's own choice is always among the N candidates (false: all N sampled, as in "
        "the paper). The executed action is still the mean of the E best first actions.",
    )
    selection: SelectionRule = Field(
        "elites", description="How the scored trajectories give the action: elites = the "
        "mean first action of the E best (the paper's); softmax = the mean first action "
        "of all N weighted by softmax(z / temperature), z the return in standard "
        "deviations of the state's N returns (MPPI-style weighting: less weight on the "
        "one sample the value happens to rate highest).",
    )
    temperature: float = Field(
        1.0, gt=0.0, description="Temperature of the softmax selection, in standard "
        "deviations of a state's N returns: large gives the plain mean of the N samples, "
        "small the single best. Unused by elites selection.",
    )
    autocast: Literal["none", "bf16"] = Field(
        "none", description="bf16: run policy and dynamics networks under bfloat16 "
        "autocast (AMX/AVX512-BF16 on CPU); rewards and returns stay float32.",
    )

    @field_validator("elites")
    @classmethod
    def _elites_at_most_trajectories(cls, value: int, info: ValidationInfo) -> int:
        n = info.data.get("trajectories")
        if n is not None and value > n:
            raise ValueError(f"elites (E={value}) must be at most trajectories (N={n})")
        return value


def check_compatible(task: Task, policy: Policy, dynamics: DynamicsModel) -> None:
    """Refuse a policy or model built for another task, in one line.

    Raises:
        UserError: an observation, action or state size that differs.
    """
    p_obs, p_act = policy.obs_size, policy.action_size
    if p_obs != task.obs_size or p_act != task.action_size:
        raise UserError(
            f"the policy takes observations of {p_obs} and gives actions of {p_act}, but "
            f"the task has observations of {task.obs_size} and actions of "
            f"{task.action_size}: was it trained for another object or actuation?"
        )
    layout, d_act = dynamics.layout, dynamics.action_size
    if layout.size != task.layout.size:
        raise UserError(
            f"the dynamics model predicts states of {layout.size} ({layout.describe()}), "
            f"but the task's state has {task.layout.size} ({task.layout.describe()})"
        )
    if d_act != task.action_size:
        raise UserError(
            f"the dynamics model takes actions of {d_act}, but the task's actions have "
            f"{task.action_size}"
        )


def resolve_gamma(options: LookaheadOptions, policy: Policy) -> float:
    """The discount: the option, else the policy's own (a
    :class:`~lookahead_cli.contracts.Discounted` policy: the value function was trained
    with it), else :data:`PPO_GAMMA`. The one place a planner's discount is resolved;
    reports give the value used (``gamma_used``)."""
    if options.gamma is not None:
        return float(options.gamma)
    if isinstance(policy, Discounted):
        return float(policy.gamma)
    return PPO_GAMMA


def validated_options(options: BaseModel | dict, cls: type[OptionsT]) -> OptionsT:
    """``options`` as a planner's own options class (validated when given as a dict or
    another model).

    Raises:
        UserError: options that fail validation (one line, under ``planner.options``).
    """
    if isinstance(options, cls):
        return options
    raw = options.model_dump() if isinstance(options, BaseModel) else options
    try:
        return cls.model_validate(raw)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, "planner.options")) from exc


class LookaheadPlannerPlugin(PlannerPlugin):
    """Model-Based Lookahead: policy rollouts in the learned model, E-best averaging."""

    Options = LookaheadOptions
    summary = ("Model-Based Lookahead (PPO-MPC): N policy rollouts of H model steps, "
               "mean first action of the E best")

    def create(
        self,
        options: BaseModel,
        task: Task,
        policy: Policy,
        dynamics: DynamicsModel,
        device: torch.device,
        seed: int,
    ) -> LookaheadPlanner:
        """A planner for ``task`` guided by ``policy`` in ``dynamics``.

        Raises:
            UserError: options that fail validation, or incompatible networks.
        """
        opts = validated_options(options, LookaheadOptions)
        check_compatible(task, policy, dynamics)
        return LookaheadPlanner(
            task, policy, dynamics,
            horizon=opts.horizon, trajectories=opts.trajectories, elites=opts.elites,
            gamma=resolve_gamma(opts, policy), bootstrap=opts.bootstrap,
            autocast=opts.autocast, device=device, seed=seed,
            exploration_std=opts.exploration_std, std_scale=opts.std_scale,
            mean_candidate=opts.mean_candidate, selection=opts.selection,
            temperature=opts.temperature,
        )


class CEMOptions(Options):
    """Options of the cross-entropy planner (:class:`~.cem.CEMPlanner`). Defaults: a
    half-second plan of three knots, searched again every ten control steps, the smaller
    of the two searches measured in docs/training.md, *A search with no policy* (the
    larger, which reached the paper's goals through the simulator: horizon 60, knots 6,
    population 128, elites 12, iterations 4, replan_every 15)."""

    horizon: int = Field(30, ge=1, description="Imagined control steps per sequence (a "
                         "multiple of knots).")
    knots: int = Field(3, ge=1, description="Actions per sequence, each held for "
                       "horizon / knots control steps.")
    population: int = Field(64, ge=1, description="Sequences drawn per real state and "
                            "iteration.")
    elites: int = Field(8, ge=1, description="Best sequences the sampling Gaussian is "
                        "refitted to; at most population.")
    iterations: int = Field(3, ge=1, description="Refits per search.")
    init_std: float = Field(0.5, gt=0.0, description="Standard deviation of the sampling "
                            "Gaussian at each search's start (actions lie in [-1, 1]).")
    min_std: float = Field(0.05, ge=0.0, description="Smallest standard deviation a "
                           "refit may leave.")
    smoothing: float = Field(0.2, ge=0.0, lt=1.0, description="Weight of the previous "
                             "mean and std in each refit (0: the elites' alone).")
    replan_every: int = Field(10, ge=1, description="Control steps between searches; the "
                              "plan's actions are executed in between (at most horizon).")
    init: Literal["policy", "zero", "last_action"] = Field(
        "policy", description="Centre of an episode's first search: policy = the policy's "
        "mean action held over the horizon (the policy proposes, the search improves); "
        "last_action = the state's prev_action held (for the hand: at an episode's start, "
        "the action that holds the reset pose); zero = the middle of every joint's range "
        "(no policy consulted).")
    gamma: float = Field(1.0, ge=0.0, le=1.0, description="Discount of the imagined "
                         "rewards over the horizon.")
    bootstrap: Literal["after_horizon", "last_step", "none"] = Field(
        "none", description="As the lookahead planner's: none = the imagined rewards "
        "alone (a teacher whose policy has no trained value); after_horizon adds "
        "gamma^H V(s_{H+1}).")
    score: Literal["return", "best_step", "reach"] = Field(
        "return", description="How sequences are ranked: return = the discounted sum "
        "of imagined rewards (plus the bootstrap), the usual MPC objective; best_step = "
        "the largest single-step reward (for this task's reward, which peaks at the goal: "
        "the closest approach), "
        "every sequence whose last imagined state has fallen ranked below the others; "
        "reach = lowest cost first, the cost being the closest approach to the goal (rad) "
        "before any fall, plus position_weight times the farthest (m) the object strays "
        "from where it is held, plus 1 for a fall at any step (the search that reached "
        "the paper's goals through the simulator; needs a task that reports those "
        "distances, as the in-hand task does).")
    position_weight: float = Field(3.0, ge=0.0, description="Cost (rad) per metre the "
                                   "object strays, under score reach (3: the search that "
                                   "reached the paper's goals).")

    @field_validator("knots")
    @classmethod
    def _knots_divide_horizon(cls, value: int, info: ValidationInfo) -> int:
        horizon = info.data.get("horizon")
        if horizon is not None and (value > horizon or horizon % value):
            raise ValueError(f"knots ({value}) must divide horizon ({horizon})")
        return value

    @field_validator("elites")
    @classmethod
    def _elites_at_most_population(cls, value: int, info: ValidationInfo) -> int:
        n = info.data.get("population")
        if n is not None and value > n:
            raise ValueError(f"elites ({value}) must be at most population ({n})")
        return value

    @field_validator("replan_every")
    @classmethod
    def _replan_within_horizon(cls, value: int, info: ValidationInfo) -> int:
        horizon = info.data.get("horizon")
        if horizon is not None and value > horizon:
            raise ValueError(f"replan_every ({value}) must be at most horizon ({horizon})")
        return value


class CEMPlannerPlugin(PlannerPlugin):
    """Cross-entropy search over held-knot action sequences in the dynamics model."""

    Options = CEMOptions
    summary = ("Cross-entropy MPC: open-loop action sequences searched in the model, "
               "replanned every few steps (with the oracle: a teacher needing no policy)")

    def create(
        self,
        options: BaseModel,
        task: Task,
        policy: Policy,
        dynamics: DynamicsModel,
        device: torch.device,
        seed: int,
    ) -> CEMPlanner:
        """A cross-entropy planner for ``task`` in ``dynamics``.

        Raises:
            UserError: options that fail validation, or incompatible networks.
        """
        opts = validated_options(options, CEMOptions)
        check_compatible(task, policy, dynamics)
        if opts.score == "reach" and not isinstance(task, GoalGeometry):
            raise UserError("planner.options.score 'reach' needs a task that reports its "
                            "goal distances (rotation_distance, goal_distance); "
                            f"{type(task).__name__} does not")
        if opts.init == "last_action" and not task.layout.has("prev_action"):
            raise UserError("planner.options.init 'last_action' needs a prev_action "
                            f"component in the state; this task's is {task.layout.describe()}")
        return CEMPlanner(
            task, policy, dynamics, horizon=opts.horizon, knots=opts.knots,
            population=opts.population, elites=opts.elites, iterations=opts.iterations,
            init_std=opts.init_std, min_std=opts.min_std, smoothing=opts.smoothing,
            replan_every=opts.replan_every, init=opts.init, gamma=opts.gamma,
            bootstrap=opts.bootstrap, device=device, seed=seed, score=opts.score,
            position_weight=opts.position_weight)
