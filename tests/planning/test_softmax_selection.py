"""The softmax (MPPI-style) selection rule and the planner's use of it."""

from __future__ import annotations

import math

import pytest
import torch

from lookahead_cli.planning.lookahead import LookaheadPlanner
from lookahead_cli.planning.plugin import LookaheadOptions, LookaheadPlannerPlugin
from lookahead_cli.planning.selection import elite_mean, softmax_mean
from tests.fakes.point import GaussianPolicy, PointDynamics, PointTask


def test_weights_follow_the_formula():
    returns = torch.tensor([[1.0, 2.0, 4.0]])
    actions = torch.tensor([[[1.0], [2.0], [3.0]]])
    z = (returns - returns.mean()) / returns.std(unbiased=False)
    w = torch.softmax(z / 0.5, dim=1)
    got = softmax_mean(returns, actions, temperature=0.5, report=3)
    assert torch.allclose(got.action, (w.unsqueeze(-1) * actions).sum(dim=1), atol=1e-6)
    assert got.elites.tolist() == [[2, 1, 0]]


def test_is_unchanged_by_shifting_or_scaling_the_returns():
    g = torch.Generator().manual_seed(0)
    returns, actions = torch.randn(4, 32, generator=g), torch.rand(4, 32, 3, generator=g)
    base = softmax_mean(returns, actions, temperature=0.7).action
    moved = softmax_mean(returns * 250.0 - 40.0, actions, temperature=0.7).action
    assert torch.allclose(base, moved, atol=1e-5)


def test_limits_are_the_plain_mean_and_the_single_best():
    g = torch.Generator().manual_seed(1)
    returns, actions = torch.randn(5, 64, generator=g), torch.rand(5, 64, 2, generator=g)
    hot = softmax_mean(returns, actions, temperature=1e4).action
    assert torch.allclose(hot, actions.mean(dim=1), atol=1e-3)
    cold = softmax_mean(returns, actions, temperature=1e-3).action
    assert torch.allclose(cold, elite_mean(returns, actions, 1).action, atol=1e-5)


def test_diverged_trajectories_get_no_weight_and_all_diverged_average_alike():
    returns = torch.tensor([[0.0, -math.inf, 1.0], [-math.inf, -math.inf, -math.inf]])
    actions = torch.tensor([[[0.0], [100.0], [1.0]], [[1.0], [2.0], [3.0]]])
    got = softmax_mean(returns, actions, temperature=1.0, report=1)
    assert torch.isfinite(got.action).all()
    assert 0.0 < float(got.action[0, 0]) < 1.0  # the -inf trajectory's 100 is ignored
    assert float(got.action[1, 0]) == pytest.approx(2.0)
    # identical returns: every trajectory alike
    same = softmax_mean(torch.ones(1, 4), torch.arange(4.0).view(1, 4, 1), 0.1)
    assert float(same.action[0, 0]) == pytest.approx(1.5)


def test_refuses_a_temperature_that_is_not_positive():
    with pytest.raises(ValueError, match="temperature > 0"):
        softmax_mean(torch.zeros(1, 2), torch.zeros(1, 2, 1), 0.0)
    with pytest.raises(ValueError, match="greater than 0"):
        LookaheadOptions(temperature=0.0)


def make(selection: str, temperature: float = 1.0) -> LookaheadPlanner:
    return LookaheadPlanner(PointTask(2), GaussianPolicy(2, std=2.0), PointDynamics(2),
                            horizon=1, trajectories=512, elites=2, gamma=0.99,
                            bootstrap="after_horizon", autocast="none",
                            device=torch.device("cpu"), seed=0, selection=selection,
                            temperature=temperature)


def test_the_planner_acts_on_the_weighted_mean_of_its_own_trajectories():
    state = torch.tensor([[0.0, 0.0, 0.0, 0.0], [0.2, -0.1, 0.0, 0.0]])
    goal = torch.tensor([[0.2, -0.3], [0.0, 0.2]])
    d = make("softmax", 0.5).plan_details(state, goal)
    expected = softmax_mean(d.returns, d.first_actions, 0.5, report=2)
    assert torch.allclose(d.action, expected.action)
    assert torch.equal(d.elites, expected.elites)
    # The same samples (same seed) under elites selection give the top-2 mean instead.
    e = make("elites").plan_details(state, goal)
    assert torch.equal(e.first_actions, d.first_actions)
    assert not torch.allclose(e.action, d.action)


def test_the_plugin_passes_selection_and_temperature():
    plugin = LookaheadPlannerPlugin()
    planner = plugin.create(LookaheadOptions(selection="softmax", temperature=0.3,
                                             trajectories=8), PointTask(2),
                            GaussianPolicy(2), PointDynamics(2), torch.device("cpu"), 0)
    assert (planner.selection, planner.temperature) == ("softmax", 0.3)
    assert LookaheadOptions().selection == "elites"  # the paper's rule stays the default
