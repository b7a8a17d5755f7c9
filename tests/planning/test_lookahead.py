"""The planner's mathematics on the analytic point task."""

from __future__ import annotations

import pytest
import torch

from lookahead_cli.errors import UserError
from lookahead_cli.planning.lookahead import LookaheadPlanner
from lookahead_cli.planning.plugin import LookaheadOptions, LookaheadPlannerPlugin
from lookahead_cli.planning.rollout import sample_actions
from tests.fakes.point import STEP, GaussianPolicy, PointDynamics, PointTask


def make(policy=None, dynamics=None, **kw) -> LookaheadPlanner:
    settings = dict(horizon=1, trajectories=256, elites=2, gamma=0.99,
                    bootstrap="after_horizon", autocast="none",
                    device=torch.device("cpu"), seed=0)
    settings.update(kw)
    return LookaheadPlanner(PointTask(2), policy or GaussianPolicy(2, std=2.0),
                            dynamics or PointDynamics(2), **settings)


def test_picks_the_analytic_optimum_for_every_env():
    # Reward -|pos + STEP*a - goal|^2, V = 0: the optimal first action is
    # clip((goal - pos) / STEP). A wide zero-mean Gaussian covers [-1, 1]^2.
    pos = torch.tensor([[0.0, 0.0], [0.2, -0.1], [-0.3, 0.4], [0.9, 0.9], [0.0, 0.5]])
    goal = torch.tensor([[0.2, -0.3], [0.0, 0.2], [-0.6, 0.1], [0.0, 0.0], [0.4, 0.5]])
    state = torch.cat([pos, torch.zeros_like(pos)], dim=1)
    best = ((goal - pos) / STEP).clamp(-1, 1)
    planner = make(trajectories=8192, elites=1)
    action = planner.plan(state, goal)
    assert action.shape == (5, 2)
    assert torch.allclose(action, best, atol=0.1), (action, best)
    # Averaging a few elites stays close too.
    action4 = make(trajectories=8192, elites=4).plan(state, goal)
    assert torch.allclose(action4, best, atol=0.15)


@pytest.mark.parametrize("horizon", [1, 3])
@pytest.mark.parametrize("bootstrap", ["after_horizon", "last_step"])
def test_returns_follow_the_formula(horizon, bootstrap):
    # A near-deterministic policy with gain 0.5 and V(obs) = -|goal - pos|^2 + 3.
    policy = GaussianPolicy(2, gain=0.5, std=1e-6, value_weight=1.0, value_bias=3.0)
    gamma = 0.9
    state = torch.tensor([[0.4, -0.2, 0.0, 0.0]])
    goal = torch.tensor([[-0.1, 0.3]])
    planner = make(policy, horizon=horizon, trajectories=4, elites=1, gamma=gamma,
                   bootstrap=bootstrap)
    details = planner.plan_details(state, goal)
    # Hand-rolled trajectory: a = 0.5 * (goal - pos) / STEP, pos' = pos + STEP * a.
    pos, expected, states = state[0, :2].clone(), 0.0, [state[0, :2].clone()]
    for h in range(horizon):
        a = (0.5 * (goal[0] - pos) / STEP).clamp(-1, 1)
        pos = pos + STEP * a
        states.append(pos.clone())
        expected += gamma**h * -float(((pos - goal[0]) ** 2).sum())
    boot = states[horizon] if bootstrap == "after_horizon" else states[horizon - 1]
    expected += gamma**horizon * (-float(((goal[0] - boot) ** 2).sum()) + 3.0)
    assert details.returns.shape == (1, 4)
    assert torch.allclose(details.returns, torch.full((1, 4), expected), atol=1e-4)


def test_elites_equal_to_n_average_every_first_action():
    planner = make(trajectories=64, elites=64, horizon=2)
    state = torch.tensor([[0.1, 0.2, 0.0, 0.0], [0.5, -0.5, 0.1, 0.1]])
    goal = torch.zeros(2, 2)
    d = planner.plan_details(state, goal)
    assert d.first_actions.shape == (2, 64, 2)
    assert torch.allclose(d.action, d.first_actions.mean(dim=1), atol=1e-6)
    assert (d.first_actions.abs() <= 1.0).all()


def test_one_elite_is_the_best_trajectory():
    planner = make(trajectories=128, elites=1, horizon=2)
    state = torch.tensor([[0.1, 0.2, 0.0, 0.0], [0.5, -0.5, 0.1, 0.1], [0, 0, 0, 0.0]])
    goal = torch.tensor([[0.3, 0.3], [0.0, 0.0], [-0.5, 0.2]])
    d = planner.plan_details(state, goal)
    best = d.returns.argmax(dim=1)
    assert torch.equal(d.action, d.first_actions[torch.arange(3), best])
    assert torch.equal(d.elites[:, 0], best)


class CountingPolicy(GaussianPolicy):
    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.rows: list[int] = []

    def distribution_and_value(self, obs):
        self.rows.append(obs.shape[0])
        return super().distribution_and_value(obs)


@pytest.mark.parametrize("bootstrap", ["after_horizon", "last_step"])
def test_shapes_for_many_environments_in_one_batch(bootstrap):
    dynamics, policy = PointDynamics(2), CountingPolicy(2)
    planner = make(policy, dynamics, trajectories=33, elites=5, horizon=4,
                   bootstrap=bootstrap)
    state, goal = torch.randn(17, 4) * 0.5, torch.randn(17, 2) * 0.5
    d = planner.plan_details(state, goal)
    assert d.action.shape == (17, 2)
    assert d.returns.shape == (17, 33) and d.elites.shape == (17, 5)
    # One model call per horizon step, each over all environments x trajectories.
    assert dynamics.calls == [(17 * 33, 4)] * 4
    # The first policy pass runs on the real states only; after_horizon adds V(s_5).
    extra = [17 * 33] if bootstrap == "after_horizon" else []
    assert policy.rows == [17] + [17 * 33] * 3 + extra


def test_deterministic_for_a_seed():
    state, goal = torch.randn(3, 4) * 0.5, torch.randn(3, 2) * 0.5
    a = make(seed=7).plan(state, goal)
    b = make(seed=7).plan(state, goal)
    c = make(seed=8).plan(state, goal)
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    # The global RNG plays no part.
    torch.manual_seed(123)
    assert torch.equal(make(seed=7).plan(state, goal), a)


def test_sampling_other_distributions_is_deterministic_and_isolated():
    gen = torch.Generator().manual_seed(3)
    dist = torch.distributions.Uniform(torch.zeros(5, 2), torch.ones(5, 2))
    torch.manual_seed(0)
    before = torch.rand(1)
    torch.manual_seed(0)
    x = sample_actions(dist, gen)
    after = torch.rand(1)
    assert torch.equal(before, after)  # the global stream was not consumed
    assert x.shape == (5, 2)
    y = sample_actions(dist, torch.Generator().manual_seed(3))
    assert torch.equal(x, y)


def test_bf16_autocast_runs_and_stays_close():
    policy = GaussianPolicy(2, gain=0.5, std=0.3, value_weight=1.0)
    state, goal = torch.randn(4, 4) * 0.5, torch.randn(4, 2) * 0.5
    fp32 = make(policy, trajectories=512, elites=2, horizon=2).plan_details(state, goal)
    bf16 = make(policy, trajectories=512, elites=2, horizon=2,
                autocast="bf16").plan_details(state, goal)
    assert bf16.action.dtype == torch.float32 and torch.isfinite(bf16.action).all()
    # The samples are the same to bf16 precision; the elite choice may differ.
    assert torch.allclose(bf16.first_actions, fp32.first_actions, atol=0.05)
    assert (bf16.action - fp32.action).abs().max() < 0.5


def test_options_validate_elites_against_trajectories_in_one_line():
    with pytest.raises(ValueError, match=r"elites \(E=5\) must be at most trajectories \(N=4\)"):
        LookaheadOptions(trajectories=4, elites=5)
    defaults = LookaheadOptions()
    assert (defaults.horizon, defaults.trajectories, defaults.elites) == (2, 1024, 2)
    assert defaults.bootstrap == "after_horizon"


def test_plugin_creates_a_planner_and_refuses_mismatched_networks():
    plugin = LookaheadPlannerPlugin()
    task = PointTask(2)
    planner = plugin.create(LookaheadOptions(trajectories=8), task, GaussianPolicy(2),
                            PointDynamics(2), torch.device("cpu"), seed=0)
    assert planner.gamma == 0.99 and planner.plan(torch.zeros(1, 4), torch.zeros(1, 2)).shape \
        == (1, 2)
    with pytest.raises(UserError, match="policy takes observations of 9"):
        plugin.create(LookaheadOptions(), task, GaussianPolicy(3), PointDynamics(2),
                      torch.device("cpu"), seed=0)
    with pytest.raises(UserError, match="dynamics model predicts states of 6"):
        plugin.create(LookaheadOptions(), task, GaussianPolicy(2), PointDynamics(3),
                      torch.device("cpu"), seed=0)
