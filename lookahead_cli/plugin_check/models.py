"""``lookahead check dynamics|policy|planner``: the contracts of the learned parts, on a
simulator's task.

Each check builds the plugin's object for the task of a simulator (its layout, sizes and
reward) and checks what the core relies on: shapes, finiteness, actions in ``[-1, 1]``,
determinism where the contract promises it, and that ``save`` then ``load`` gives the
same outputs. The report is :class:`~lookahead_cli.plugin_check.CheckReport`.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import BaseModel, Field

from ..checks import label_of
from ..config import Options
from ..contracts import Policy, TrainContext, VectorEnv
from ..layouts import FullLayout, differences
from .report import CheckReport, Raised, call_plugin

_call = call_plugin
_Raised = Raised


def _tensor_problem(what: str, value: Any, shape: tuple[int, ...],
                    bounded: bool = False) -> str:
    """Why ``value`` is not a finite tensor of ``shape`` (in ``[-1, 1]`` when
    ``bounded``); empty when it is."""
    if not isinstance(value, torch.Tensor):
        return f"{what} returned {type(value).__name__}, not a torch.Tensor"
    if tuple(value.shape) != shape:
        return f"{what} returned shape {list(value.shape)}, expected {list(shape)}"
    if not torch.isfinite(value).all():
        return f"{what} returned non-finite values"
    if bounded and value.abs().max().item() > 1.0 + 1e-6:
        return f"{what} returned actions outside [-1, 1] (largest |a| " \
               f"{value.abs().max().item():.3g})"
    return ""


def _states(env: VectorEnv, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    state, goal = env.reset(seed=seed)
    return torch.as_tensor(np.asarray(state)), torch.as_tensor(np.asarray(goal))


# --------------------------------------------------------------------------- dynamics


class DynamicsCheckOptions(Options):
    """Settings of :func:`check_dynamics`."""

    batch: int = Field(16, ge=2, le=4096, description="States predicted at once.")
    seed: int = Field(0, description="Seed of the states and actions.")
    atol: float = Field(1e-5, gt=0, description="Tolerance of batch-independence and "
                        "round-trip comparisons.")


def check_dynamics(factory: Any, options: BaseModel, layout: FullLayout,
                   settings: DynamicsCheckOptions | None = None,
                   label: str | None = None) -> CheckReport:
    """Check a dynamics plugin on ``layout`` (an untrained model: the contract, not the
    fit): ``create`` keeps the layout, ``predict`` gives finite ``[B, S]`` next states,
    deterministically, row by row as in a batch, and ``save``/``load`` keeps them.

    Args:
        factory: a :class:`~lookahead_cli.contracts.DynamicsPlugin` instance.
        options: its validated options.
        layout: the state layout and action size to build the model for.
        settings: batch and seed (default :class:`DynamicsCheckOptions`).
        label: how failures name the plugin.
    """
    s = settings or DynamicsCheckOptions()
    report = CheckReport(label or label_of(factory), "dynamics")
    action_size = int(layout.action_size or 0)
    device = torch.device("cpu")
    try:
        model = _call(report, "create", "create()", factory.create, layout.state, action_size,
                      options, device)
    except _Raised:
        return report
    got = FullLayout(model.layout, int(model.action_size))
    diff = differences(FullLayout(layout.state, action_size), got)
    if diff:
        report.add("create", "fail", f"the model's layout differs from the one it was "
                   f"created for ({' and '.join(diff)}): {got.describe()}")
        return report
    report.add("create", "pass", got.describe())
    gen = torch.Generator().manual_seed(s.seed)
    state = torch.randn(s.batch, layout.state.size, generator=gen)
    action = torch.rand(s.batch, action_size, generator=gen) * 2 - 1
    try:
        out = _call(report, "predict", "predict()", model.predict, state, action)
        problem = _tensor_problem("predict()", out, tuple(state.shape))
        if problem:
            report.add("predict", "fail", problem)
            return report
        report.add("predict", "pass", f"[{s.batch}, {layout.state.size}], finite")
        again = _call(report, "deterministic", "predict()", model.predict, state, action)
        report.add("deterministic", "pass" if torch.equal(out, again) else "fail",
                   "the same input predicts the same output" if torch.equal(out, again)
                   else "predict() gave two different outputs for one input (eval mode?)")
        rows = torch.cat([_call(report, "batch_independent", "predict()", model.predict,
                                state[i:i + 1], action[i:i + 1]) for i in range(s.batch)])
        ok = torch.allclose(rows, out, atol=s.atol, rtol=1e-4)
        report.add("batch_independent", "pass" if ok else "fail",
                   "row by row equals the batch" if ok else
                   f"one row at a time differs from the batch by "
                   f"{(rows - out).abs().max().item():.3g}")
        with tempfile.TemporaryDirectory(prefix="lookahead-check-") as tmp:
            _call(report, "save_load", "save()", model.save, Path(tmp) / "model")
            loaded = _call(report, "save_load", "load()", factory.load, Path(tmp) / "model",
                           device)
            back = _call(report, "save_load", "the loaded model's predict()", loaded.predict,
                         state, action)
        ok = torch.allclose(back, out, atol=s.atol, rtol=1e-4)
        report.add("save_load", "pass" if ok else "fail",
                   "the loaded model predicts the same" if ok else
                   f"the loaded model's predictions differ by {(back - out).abs().max():.3g}")
    except _Raised:
        pass
    return report


# --------------------------------------------------------------------------- policy


class PolicyCheckOptions(Options):
    """Settings of :func:`check_policy`."""

    steps: int = Field(256, ge=1, description="Environment steps the policy is trained "
                       "for (over all copies): enough for one update, not to learn.")
    num_envs: int = Field(4, ge=1, le=256, description="Environment copies trained on and "
                          "acted for.")
    seed: int = Field(0, description="Seed of the environment and the training.")
    atol: float = Field(1e-5, gt=0, description="Tolerance of the save/load comparison.")


def check_policy(factory: Any, options: BaseModel, env: VectorEnv,
                 settings: PolicyCheckOptions | None = None,
                 label: str | None = None) -> CheckReport:
    """Check a policy plugin on ``env``: ``train`` (a few steps) gives a policy of the
    task's sizes; ``act`` gives finite actions in ``[-1, 1]``, deterministic ones when
    asked; ``distribution_and_value`` gives ``[B]`` values and ``[B, A]`` samples; ``save``
    then ``load`` acts the same.

    Args:
        factory: a :class:`~lookahead_cli.contracts.PolicyPlugin` instance.
        options: its validated options.
        env: the environment to train on (the caller closes it).
        settings: steps, copies and seed (default :class:`PolicyCheckOptions`).
        label: how failures name the plugin.
    """
    s = settings or PolicyCheckOptions()
    report = CheckReport(label or label_of(factory), "policy")
    task, n = env.task, env.num_envs
    with tempfile.TemporaryDirectory(prefix="lookahead-check-") as tmp:
        ctx = TrainContext(run_dir=Path(tmp), total_steps=s.steps, device=torch.device("cpu"),
                           seed=s.seed, resume_from=None, log=lambda step, metrics: None,
                           should_stop=lambda: False)
        try:
            policy = _call(report, "train", "train()", factory.train, env, options, ctx)
            if not isinstance(policy, Policy):
                report.add("train", "fail", f"train() returned {type(policy).__name__}, "
                           "not a Policy")
                return report
            sizes = (policy.obs_size, policy.action_size)
            if sizes != (task.obs_size, task.action_size):
                report.add("train", "fail", f"the policy takes observations of {sizes[0]} "
                           f"and gives actions of {sizes[1]}, the task has {task.obs_size} "
                           f"and {task.action_size}")
                return report
            report.add("train", "pass", f"{s.steps} steps; obs {sizes[0]}, action {sizes[1]}")
            state, goal = _states(env, s.seed)
            obs = task.observe(state, goal)
            with torch.no_grad():
                act = _call(report, "act", "act()", policy.act, obs, False)
                problem = _tensor_problem("act()", act, (n, task.action_size), bounded=True)
                report.add("act", "fail" if problem else "pass",
                           problem or f"[{n}, {task.action_size}] in [-1, 1]")
                mean = _call(report, "deterministic", "act(deterministic=True)", policy.act,
                             obs, True)
                again = _call(report, "deterministic", "act(deterministic=True)", policy.act,
                              obs, True)
                same = isinstance(mean, torch.Tensor) and torch.equal(mean, again)
                report.add("deterministic", "pass" if same else "fail",
                           "act(deterministic=True) repeats itself" if same else
                           "act(deterministic=True) gave two different actions for one "
                           "observation")
                dist, value = _call(report, "distribution_and_value",
                                    "distribution_and_value()",
                                    policy.distribution_and_value, obs)
                sample = _call(report, "distribution_and_value", "the distribution's sample()",
                               dist.sample)
                problem = (_tensor_problem("distribution_and_value() value", value, (n,))
                           or _tensor_problem("a sample of the distribution", sample,
                                              (n, task.action_size)))
                report.add("distribution_and_value", "fail" if problem else "pass",
                           problem or f"value [{n}], samples [{n}, {task.action_size}]")
                _call(report, "save_load", "save()", policy.save, Path(tmp) / "saved")
                loaded = _call(report, "save_load", "load()", factory.load,
                               Path(tmp) / "saved", torch.device("cpu"))
                back = _call(report, "save_load", "the loaded policy's act()", loaded.act,
                             obs, True)
            ok = isinstance(back, torch.Tensor) and same and \
                torch.allclose(back, mean, atol=s.atol, rtol=1e-4)
            report.add("save_load", "pass" if ok else "fail",
                       "the loaded policy acts the same" if ok else
                       "the loaded policy's deterministic actions differ from the saved one's")
        except _Raised:
            pass
    return report


# --------------------------------------------------------------------------- planner


class PlannerCheckOptions(Options):
    """Settings of :func:`check_planner`."""

    num_envs: int = Field(4, ge=1, le=256, description="Real states planned for at once.")
    seed: int = Field(0, description="Seed of the states and of both planners.")


class _StandInPolicy(Policy):
    """What the planner is given to check it: Normal(0, 0.5) actions, value 0."""

    def __init__(self, obs_size: int, action_size: int) -> None:
        self.obs_size, self.action_size = obs_size, action_size

    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        return torch.zeros(obs.shape[0], self.action_size)

    def distribution_and_value(self, obs: torch.Tensor) -> tuple[Any, torch.Tensor]:
        mean = torch.zeros(obs.shape[0], self.action_size)
        return torch.distributions.Normal(mean, 0.5), torch.zeros(obs.shape[0])

    def save(self, directory: Path) -> None:  # pragma: no cover - never saved
        raise NotImplementedError


def check_planner(factory: Any, options: BaseModel, env: VectorEnv,
                  settings: PlannerCheckOptions | None = None,
                  label: str | None = None) -> CheckReport:
    """Check a planner plugin on ``env``'s task, with a stand-in policy (Normal(0, 0.5),
    value 0) and the no-change model: ``plan`` gives finite ``[B, A]`` actions in
    ``[-1, 1]`` for real states; two planners made with one seed plan alike; ``reset``
    works.

    Args:
        factory: a :class:`~lookahead_cli.contracts.PlannerPlugin` instance.
        options: its validated options.
        env: gives the real states planned for (the caller closes it).
        settings: copies and seed (default :class:`PlannerCheckOptions`).
        label: how failures name the plugin.
    """
    from ..data.model_errors import NoChange

    s = settings or PlannerCheckOptions()
    report = CheckReport(label or label_of(factory), "planner")
    task, n = env.task, env.num_envs
    policy = _StandInPolicy(task.obs_size, task.action_size)
    model = NoChange(task.layout, task.action_size)
    device = torch.device("cpu")
    try:
        state, goal = _states(env, s.seed)
        planners = [_call(report, "create", "create()", factory.create, options, task,
                          policy, model, device, s.seed) for _ in range(2)]
        report.add("create", "pass", "with a stand-in policy and the no-change model")
        with torch.no_grad():
            first = _call(report, "plan", "plan()", planners[0].plan, state, goal)
            problem = _tensor_problem("plan()", first, (n, task.action_size), bounded=True)
            report.add("plan", "fail" if problem else "pass",
                       problem or f"[{n}, {task.action_size}] in [-1, 1]")
            second = _call(report, "seeded", "plan()", planners[1].plan, state, goal)
            same = isinstance(first, torch.Tensor) and isinstance(second, torch.Tensor) \
                and torch.equal(first, second)
            report.add("seeded", "pass" if same else "fail",
                       f"two planners made with seed {s.seed} plan alike" if same else
                       f"two planners made with seed {s.seed} planned different actions "
                       "for the same states")
            _call(report, "reset", "reset()", planners[0].reset)
            report.add("reset", "pass", "reset() between episodes")
    except _Raised:
        pass
    return report
