"""Normalisers, the actor-critic heads, the planner call and save/load round trips."""

from __future__ import annotations

import pytest
import torch
from lookahead_ppo.config import PPOOptions
from lookahead_ppo.modules import ActorCritic
from lookahead_ppo.plugin import PPOPlugin, PPOPolicy

from lookahead_cli.errors import UserError
from lookahead_cli.nn.normalizer import RunningNormalizer


def _trained_like_model(options: PPOOptions, obs_size=5, action_size=3) -> ActorCritic:
    torch.manual_seed(0)
    model = ActorCritic(obs_size, action_size, options)
    model.obs_norm.update(torch.randn(200, obs_size) * 3 + 2)
    model.value_norm.update(torch.randn(100, 1) * 4 - 1)
    return model.eval()


def test_running_normalizer_matches_batch_statistics():
    torch.manual_seed(0)
    data = torch.randn(1000, 4, dtype=torch.float64) * torch.tensor([1, 2, 3, 4]) + 7
    norm = RunningNormalizer(4, clip=None)
    for chunk in data.split(137):
        norm.update(chunk)
    torch.testing.assert_close(norm.mean, data.mean(0))
    torch.testing.assert_close(norm.var, data.var(0, unbiased=False))
    y = norm.normalize(data.float())
    assert y.mean(0).abs().max() < 1e-4 and (y.std(0) - 1).abs().max() < 1e-2
    torch.testing.assert_close(norm.denormalize(y), data.float(), atol=1e-4, rtol=1e-5)
    clipped = RunningNormalizer(4, clip=5.0)
    clipped.load_state_dict(norm.state_dict())
    assert clipped.normalize(torch.full((1, 4), 1e6)).max().item() == 5.0


def test_value_normalisation_round_trip_and_reward_units():
    model = _trained_like_model(PPOOptions(reward_scale=0.01))
    v = torch.tensor([-3.0, 0.0, 2.5])
    torch.testing.assert_close(model.denormalize_value(model.normalize_value_target(v)), v)
    policy = PPOPolicy(model, PPOOptions(reward_scale=0.01))
    obs = torch.randn(7, 5)
    _, value = policy.distribution_and_value(obs)
    with torch.no_grad():
        _, _, vn = model(model.normalize_obs(obs))
        expected = model.value_norm.denormalize(vn.unsqueeze(-1)).squeeze(-1) / 0.01
    torch.testing.assert_close(value, expected)


@pytest.mark.parametrize("std_mode", ["head", "parameter"])
@pytest.mark.parametrize("value_network", ["shared", "separate"])
def test_distribution_and_value_in_one_batched_call(std_mode, value_network):
    opts = PPOOptions(trunk_units=[16, 8], head_units=[4], std_mode=std_mode,
                      value_network=value_network, init_std=0.5)
    policy = PPOPolicy(_trained_like_model(opts), opts)
    obs = torch.randn(1000, 5)
    dist, value = policy.distribution_and_value(obs)
    assert value.shape == (1000,)
    a = dist.sample()
    assert a.shape == (1000, 3)
    assert dist.log_prob(a).shape == (1000,)
    # the mean is the deterministic action (before the clip) and the std starts at init
    torch.testing.assert_close(dist.mean.clamp(-1, 1), policy.act(obs, deterministic=True))
    assert dist.stddev.mean().item() == pytest.approx(0.5, rel=0.05)
    # a row's result does not depend on its batch
    d1, v1 = policy.distribution_and_value(obs[:3])
    torch.testing.assert_close(d1.mean, dist.mean[:3])
    torch.testing.assert_close(v1, value[:3])


def test_std_head_is_separate_from_the_mean_head():
    opts = PPOOptions(trunk_units=[8])
    model = ActorCritic(4, 2, opts)
    names = {n.split(".")[0] for n, _ in model.named_parameters()}
    assert {"trunk", "mu_head", "std_head", "value_head"} <= names
    assert isinstance(model.trunk[1], torch.nn.ELU)


def test_save_load_round_trip_gives_identical_actions(tmp_path):
    opts = PPOOptions(trunk_units=[32, 16], std_mode="head")
    policy = PPOPolicy(_trained_like_model(opts), opts)
    policy.save(tmp_path / "policy")
    loaded = PPOPlugin().load(tmp_path / "policy", torch.device("cpu"))
    obs = torch.randn(64, 5) * 3
    torch.testing.assert_close(loaded.act(obs, deterministic=True),
                               policy.act(obs, deterministic=True), rtol=0, atol=0)
    torch.manual_seed(3)
    a1 = policy.act(obs)
    torch.manual_seed(3)
    a2 = loaded.act(obs)
    torch.testing.assert_close(a1, a2, rtol=0, atol=0)
    d1, v1 = policy.distribution_and_value(obs)
    d2, v2 = loaded.distribution_and_value(obs)
    torch.testing.assert_close(v1, v2, rtol=0, atol=0)
    torch.testing.assert_close(d1.stddev, d2.stddev, rtol=0, atol=0)
    assert loaded.obs_size == 5 and loaded.action_size == 3


def test_load_rejects_a_directory_that_is_not_a_policy(tmp_path):
    with pytest.raises(UserError, match="not a ppo policy directory"):
        PPOPlugin().load(tmp_path, torch.device("cpu"))


def test_bad_observation_shape_is_a_user_error():
    opts = PPOOptions(trunk_units=[8])
    policy = PPOPolicy(ActorCritic(4, 2, opts), opts)
    with pytest.raises(UserError, match=r"\[B, 4\]"):
        policy.act(torch.zeros(3, 5))


def test_log_std_clamp_lets_the_gradient_pull_back_but_not_further_out():
    from lookahead_ppo.modules import ReturningClamp

    x = torch.tensor([-6.0, -1.0, 0.5, 0.5], requires_grad=True)
    y = ReturningClamp.apply(x, -5.0, 0.0)
    assert y.tolist() == [-5.0, -1.0, 0.0, 0.0]
    # d loss / d y: positive = descent lowers y; negative = descent raises y
    y.backward(torch.tensor([-1.0, 2.0, 3.0, -4.0]))
    # below the floor a raise is let through; inside all pass; above the cap only a lowering
    assert x.grad.tolist() == [-1.0, 2.0, 3.0, 0.0]
