"""The planner split: the imagined-rollout evaluator and the elite selection rule."""

from __future__ import annotations

import contextlib

import pytest
import torch

from lookahead_cli.planning.lookahead import LookaheadPlanner
from lookahead_cli.planning.rollout import ImaginedRollout, sample_actions
from lookahead_cli.planning.selection import elite_mean
from tests.fakes.point import GaussianPolicy, PointDynamics, PointTask


def fused_plan(task, policy, dynamics, state, goal, *, horizon, n, elites, gamma, bootstrap,
               autocast, generator):
    """The planner as one function, as it was written before the split (the oracle)."""
    bf16 = autocast == "bf16"
    scope = torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()

    def fp32():
        return torch.autocast("cpu", enabled=False) if bf16 else contextlib.nullcontext()

    with torch.no_grad(), scope:
        batch = state.shape[0]
        with fp32():
            obs = task.observe(state, goal)
        dist, value = policy.distribution_and_value(obs)
        s, g = state.repeat_interleave(n, dim=0), goal.repeat_interleave(n, dim=0)
        returns = torch.zeros(batch * n)
        discount, first, boot = 1.0, None, None
        for h in range(horizon):
            if h > 0:
                with fp32():
                    obs = task.observe(s, g)
                dist, value = policy.distribution_and_value(obs)
            if h == horizon - 1 and bootstrap == "last_step":
                boot = value.float().reshape(-1)
                if h == 0:
                    boot = boot.repeat_interleave(n)
            with fp32():
                action = sample_actions(dist, generator, n if h == 0 else 1).clamp_(-1.0, 1.0)
            s_next = dynamics.predict(s, action).float()
            with fp32():
                returns += discount * task.reward(s, action, s_next, g).float().reshape(-1)
            discount *= gamma
            first = action if first is None else first
            s = s_next
        if boot is None:
            with fp32():
                obs = task.observe(s, g)
            boot = policy.distribution_and_value(obs)[1].float().reshape(-1)
        returns = torch.nan_to_num(returns + discount * boot, nan=-torch.inf).view(batch, n)
    first = first.view(batch, n, -1)
    idx = torch.topk(returns, elites, dim=1, sorted=True).indices
    picked = torch.gather(first, 1, idx.unsqueeze(-1).expand(-1, -1, first.shape[-1]))
    return picked.mean(dim=1), returns, first, idx


def inputs(batch: int = 3):
    gen = torch.Generator().manual_seed(4)
    state = torch.randn(batch, 4, generator=gen) * 0.5
    goal = torch.randn(batch, 2, generator=gen) * 0.5
    return state, goal


@pytest.mark.parametrize("autocast", ["none", "bf16"])
@pytest.mark.parametrize("bootstrap", ["after_horizon", "last_step"])
@pytest.mark.parametrize("horizon", [1, 2, 3])
def test_split_planner_is_bit_identical_to_the_fused_one(horizon, bootstrap, autocast):
    task, dynamics = PointTask(2), PointDynamics(2)
    policy = GaussianPolicy(2, gain=0.4, std=0.7, value_weight=2.0, value_bias=0.5)
    state, goal = inputs()
    kw = dict(horizon=horizon, elites=3, gamma=0.95, bootstrap=bootstrap, autocast=autocast)
    planner = LookaheadPlanner(task, policy, dynamics, trajectories=32, seed=11,
                               device=torch.device("cpu"), **kw)
    oracle_gen = torch.Generator().manual_seed(11)
    for _ in range(3):  # the generator carries over from call to call in both
        d = planner.plan_details(state, goal)
        action, returns, first, idx = fused_plan(task, policy, dynamics, state, goal, n=32,
                                                 generator=oracle_gen, **kw)
        assert torch.equal(d.returns, returns)
        assert torch.equal(d.first_actions, first)
        assert torch.equal(d.elites, idx)
        assert torch.equal(d.action, action)


@pytest.mark.parametrize("bootstrap", ["after_horizon", "last_step"])
def test_evaluating_the_sampled_sequences_gives_the_same_returns(bootstrap):
    task, dynamics = PointTask(2), PointDynamics(2)
    policy = GaussianPolicy(2, gain=0.4, std=0.7, value_weight=2.0, value_bias=0.5)
    state, goal = inputs()
    planner = LookaheadPlanner(task, policy, dynamics, horizon=3, trajectories=16, elites=2,
                               gamma=0.9, bootstrap=bootstrap, autocast="none",
                               device=torch.device("cpu"), seed=2)
    result = planner.rollout.evaluate(state, goal, 16, planner._sampling)
    sequences = result.sequences
    assert sequences.shape == (3, 16, 3, 2)
    assert torch.equal(sequences[:, :, 0], result.first_actions)
    calls = []
    real = policy.distribution_and_value
    policy.distribution_and_value = lambda obs: calls.append(obs.shape[0]) or real(obs)
    again = planner.rollout.evaluate_action_sequences(state, goal, sequences)
    assert torch.equal(again, result.returns)
    # Given sequences, the policy runs only for the bootstrap value.
    assert calls == [48]


def test_given_sequences_are_clipped_and_scored_by_the_model():
    task, dynamics = PointTask(1), PointDynamics(1)
    rollout = ImaginedRollout(task, GaussianPolicy(1), dynamics, horizon=2, gamma=0.5,
                              bootstrap="after_horizon", autocast="none",
                              device=torch.device("cpu"))
    state, goal = torch.tensor([[0.0, 0.0]]), torch.tensor([[1.0]])
    seqs = torch.tensor([[[[4.0], [0.0]], [[0.2], [0.2]]]])  # [1, 2, 2, 1]; 4 clips to 1
    returns = rollout.evaluate_action_sequences(state, goal, seqs)
    # pos: 0.5 then 0.5 | 0.1 then 0.2; reward -(pos - 1)^2; V = 0.
    expected = torch.tensor([[-0.25 + 0.5 * -0.25, -0.81 + 0.5 * -0.64]])
    torch.testing.assert_close(returns, expected)
    with pytest.raises(ValueError, match="must be"):
        rollout.evaluate_action_sequences(state, goal, seqs[:, :, :1])


def test_elite_mean_averages_the_best_first_actions():
    returns = torch.tensor([[1.0, 5.0, 3.0, -torch.inf], [0.0, -1.0, 2.0, 1.0]])
    first = torch.arange(16, dtype=torch.float32).view(2, 4, 2)
    chosen = elite_mean(returns, first, 2)
    assert chosen.elites.tolist() == [[1, 2], [2, 3]]
    assert chosen.action.tolist() == [[3.0, 4.0], [13.0, 14.0]]
    with pytest.raises(ValueError, match="1 <= E <= N"):
        elite_mean(returns, first, 5)


def test_exploration_noise_widens_the_sampled_actions_and_zero_changes_nothing():
    from lookahead_cli.planning.rollout import PolicySampling

    loc = torch.zeros(4, 3)
    dist = torch.distributions.Independent(torch.distributions.Normal(loc, 0.1), 1)
    plain = sample_actions(dist, torch.Generator().manual_seed(3), 500).clamp_(-1.0, 1.0)
    same = PolicySampling(torch.Generator().manual_seed(3), 0.0).actions(0, dist, 4, 500)
    assert torch.equal(plain, same)  # sigma 0 is the paper's sampling, bit for bit
    wide = PolicySampling(torch.Generator().manual_seed(3), 0.5).actions(0, dist, 4, 500)
    assert wide.shape == plain.shape and wide.abs().max() <= 1.0
    # std sqrt(0.1^2 + 0.5^2) = 0.51 before clipping (0.47 after), against 0.1
    assert 0.42 < wide.std().item() < 0.52 and plain.std().item() < 0.11
    with pytest.raises(ValueError, match="exploration_std"):
        PolicySampling(torch.Generator(), -0.1)


def test_the_planner_passes_exploration_noise_to_its_sampling():
    task, policy, dynamics = PointTask(), GaussianPolicy(std=0.05), PointDynamics()
    state, goal = inputs()
    spread = {}
    for std in (0.0, 0.8):
        planner = LookaheadPlanner(task, policy, dynamics, horizon=2, trajectories=64,
                                   elites=2, gamma=0.99, bootstrap="after_horizon",
                                   autocast="none", device=torch.device("cpu"), seed=0,
                                   exploration_std=std)
        spread[std] = planner.plan_details(state, goal).first_actions.std().item()
    assert spread[0.8] > 2 * spread[0.0]


def test_no_bootstrap_scores_the_imagined_rewards_alone():
    task, dynamics = PointTask(1), PointDynamics(1)
    # V = 2 * -|goal - pos|^2 + 5: a value that would change every return
    policy = GaussianPolicy(1, value_weight=2.0, value_bias=5.0)
    state, goal = torch.tensor([[0.0, 0.0]]), torch.tensor([[1.0]])
    seqs = torch.tensor([[[[4.0], [0.0]], [[0.2], [0.2]]]])
    returns = {}
    for mode in ("none", "after_horizon"):
        rollout = ImaginedRollout(task, policy, dynamics, horizon=2, gamma=0.5,
                                  bootstrap=mode, autocast="none", device=torch.device("cpu"))
        returns[mode] = rollout.evaluate_action_sequences(state, goal, seqs)
    torch.testing.assert_close(returns["none"],
                               torch.tensor([[-0.25 + 0.5 * -0.25, -0.81 + 0.5 * -0.64]]))
    assert not torch.allclose(returns["none"], returns["after_horizon"])


def test_std_scale_narrows_the_samples_about_the_mean_of_each_row():
    from lookahead_cli.planning.rollout import PolicySampling

    loc = torch.tensor([[0.5, -0.2], [-0.3, 0.1]])
    dist = torch.distributions.Independent(torch.distributions.Normal(loc, 0.1), 1)
    plain = PolicySampling(torch.Generator().manual_seed(5)).actions(0, dist, 2, 2000)
    assert plain.abs().max() < 1.0  # nothing clipped: the comparison below is exact
    half = PolicySampling(torch.Generator().manual_seed(5), std_scale=0.5).actions(
        0, dist, 2, 2000)
    rows = loc.repeat_interleave(2000, dim=0)
    # the same draws, each moved halfway to its own row's mean
    assert torch.allclose(half - rows, 0.5 * (plain - rows), atol=1e-6)
    assert 0.045 < half[:2000].std(dim=0).min().item() < 0.055
    mean_only = PolicySampling(torch.Generator(), std_scale=0.0).actions(0, dist, 2, 3)
    assert torch.allclose(mean_only, loc.repeat_interleave(3, dim=0))
    with pytest.raises(ValueError, match="std_scale"):
        PolicySampling(torch.Generator(), std_scale=-1.0)


def test_mean_candidate_makes_trajectory_zero_of_each_state_the_policy_mean():
    from lookahead_cli.planning.rollout import PolicySampling

    loc = torch.tensor([[0.5, -0.2], [-0.3, 0.1]])
    dist = torch.distributions.Independent(torch.distributions.Normal(loc, 0.1), 1)
    sampling = PolicySampling(torch.Generator().manual_seed(2), exploration_std=0.3,
                              mean_candidate=True)
    first = sampling.actions(0, dist, 2, 4).view(2, 4, 2)
    assert torch.equal(first[:, 0], loc)  # no sample, no noise on trajectory 0
    assert not torch.allclose(first[:, 1], loc, atol=1e-3)  # the others are sampled
    # a later step: one distribution row per trajectory, trajectory 0 every 4th row
    later_loc = torch.arange(16.0).view(8, 2) / 20.0
    later = torch.distributions.Independent(torch.distributions.Normal(later_loc, 0.1), 1)
    step1 = sampling.actions(1, later, 2, 1).view(2, 4, 2)
    assert torch.equal(step1[:, 0], later_loc.view(2, 4, 2)[:, 0])
    assert not torch.allclose(step1[:, 1], later_loc.view(2, 4, 2)[:, 1], atol=1e-3)


def test_the_planner_passes_mean_candidate_to_its_sampling():
    task, policy, dynamics = PointTask(), GaussianPolicy(std=0.5), PointDynamics()
    state, goal = inputs()
    planner = LookaheadPlanner(task, policy, dynamics, horizon=2, trajectories=16,
                               elites=1, gamma=0.99, bootstrap="none", autocast="none",
                               device=torch.device("cpu"), seed=0, mean_candidate=True)
    details = planner.plan_details(state, goal)
    mean = policy.distribution_and_value(task.observe(state, goal))[0].mean
    torch.testing.assert_close(details.first_actions[:, 0], mean.clamp(-1, 1))
    assert details.first_actions[:, 1:].std(dim=1).min() > 0.1  # the rest sampled
