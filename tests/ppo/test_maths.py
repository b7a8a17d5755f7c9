"""GAE, the clipped losses, the KL and the adaptive learning rate against hand values."""

from __future__ import annotations

import pytest
import torch
from lookahead_ppo.algorithm import (
    adaptive_lr,
    bounds_loss,
    clipped_surrogate_loss,
    gaussian_kl,
    mean_saturation,
    value_loss,
)
from lookahead_ppo.storage import compute_gae


def test_gae_hand_computed_with_truncation_and_termination():
    # gamma = lam = 0.5. Env 0 is truncated at t=1 (bootstrap on V(final) = 4);
    # env 1 terminates at t=0 and is both terminated and truncated at t=2 (no
    # bootstrap: final values of 100 must be ignored).
    rewards = torch.tensor([[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]])
    values = torch.tensor([[0.5, 1.0], [1.0, 1.0], [1.5, 1.0]])
    last = torch.tensor([2.0, 1.0])
    terminated = torch.tensor([[False, True], [False, False], [False, True]])
    truncated = torch.tensor([[False, False], [True, False], [False, True]])
    final = torch.tensor([[100.0, 100.0], [4.0, 100.0], [100.0, 100.0]])
    adv, ret = compute_gae(rewards, values, last, terminated, truncated, final, 0.5, 0.5)
    # env 0: A2 = 3 + .5*2 - 1.5 = 2.5; A1 = 2 + .5*4 - 1 = 3 (cut); A0 = 1 + .5*1 - .5
    #        + .25*A1 = 1.75
    # env 1: A2 = 1 - 1 = 0; A1 = 1 + .5*1 - 1 + .25*0 = 0.5; A0 = 1 - 1 = 0 (terminated)
    expected = torch.tensor([[1.75, 0.0], [3.0, 0.5], [2.5, 0.0]])
    torch.testing.assert_close(adv, expected)
    torch.testing.assert_close(ret, expected + values)


def test_gae_with_lambda_one_is_monte_carlo():
    torch.manual_seed(0)
    rewards, values = torch.randn(6, 3), torch.randn(6, 3)
    last = torch.randn(3)
    no = torch.zeros(6, 3, dtype=torch.bool)
    _, ret = compute_gae(rewards, values, last, no, no, torch.zeros(6, 3), 0.9, 1.0)
    mc = torch.zeros(6, 3)
    g = last.clone()
    for t in reversed(range(6)):
        g = rewards[t] + 0.9 * g
        mc[t] = g
    torch.testing.assert_close(ret, mc)


def test_truncation_without_bootstrap_flag_equals_zero_final_value():
    rewards = torch.ones(2, 1)
    values = torch.zeros(2, 1)
    trunc = torch.tensor([[True], [False]])
    term = torch.zeros(2, 1, dtype=torch.bool)
    adv, _ = compute_gae(rewards, values, torch.zeros(1), term, trunc,
                         torch.zeros(2, 1), 0.99, 0.95)
    torch.testing.assert_close(adv, torch.ones(2, 1))


def test_clipped_surrogate_hand_values_and_zero_gradient_where_clipped():
    ratio = torch.tensor([1.5, 0.5, 1.1])
    old = torch.zeros(3)
    logp = ratio.log().requires_grad_(True)
    adv = torch.tensor([1.0, 1.0, -1.0])
    loss = clipped_surrogate_loss(logp, old, adv, 0.2)
    # max(-1.5, -1.2) = -1.2; max(-0.5, -0.8) = -0.5; max(1.1, 1.1) = 1.1
    assert loss.item() == pytest.approx((-1.2 - 0.5 + 1.1) / 3, abs=1e-6)
    loss.backward()
    assert logp.grad[0].item() == 0.0  # clipped: no push beyond 1 + eps
    assert logp.grad[1].item() == pytest.approx(-0.5 / 3, abs=1e-6)


def test_value_loss_clipping_takes_the_pessimistic_error():
    v = torch.tensor([2.0, 0.0])
    old = torch.tensor([1.0, 1.0])
    ret = torch.tensor([3.0, 1.0])
    # clipped values 1.2 and 0.8: errors max(1, 3.24) and max(1, 0.04)
    assert value_loss(v, old, ret, 0.2, True).item() == pytest.approx((3.24 + 1.0) / 2)
    assert value_loss(v, old, ret, 0.2, False).item() == pytest.approx(1.0)


def test_gaussian_kl_matches_torch():
    torch.manual_seed(1)
    mu0, mu1 = torch.randn(5, 3), torch.randn(5, 3)
    ls0, ls1 = torch.randn(5, 3) * 0.3, torch.randn(5, 3) * 0.3
    ref = torch.distributions.kl_divergence(
        torch.distributions.Normal(mu0, ls0.exp()), torch.distributions.Normal(mu1, ls1.exp())
    ).sum(-1).mean()
    torch.testing.assert_close(gaussian_kl(mu0, ls0, mu1, ls1), ref)


def test_adaptive_lr_rules():
    assert adaptive_lr(1e-3, 0.1, 0.016, 1e-6, 1e-2) == pytest.approx(1e-3 / 1.5)
    assert adaptive_lr(1e-3, 0.001, 0.016, 1e-6, 1e-2) == pytest.approx(1.5e-3)
    assert adaptive_lr(1e-3, 0.016, 0.016, 1e-6, 1e-2) == 1e-3
    assert adaptive_lr(9e-3, 0.0, 0.016, 1e-6, 1e-2) == 1e-2
    assert adaptive_lr(1e-6, 1.0, 0.016, 1e-6, 1e-2) == 1e-6


def test_bounds_loss_only_outside_the_soft_bound():
    assert bounds_loss(torch.tensor([[0.5, -1.0]])).item() == 0.0
    assert bounds_loss(torch.tensor([[1.6, -1.3]])).item() == pytest.approx(0.25 + 0.04)


def test_mean_saturation_counts_means_past_the_action_bounds():
    mu = torch.tensor([[0.5, -1.0, 1.2, -3.0], [0.0, 0.9, 1.0001, -0.2]])
    assert mean_saturation(mu) == pytest.approx(3 / 8)
    assert mean_saturation(torch.zeros(0, 4)) == 0.0


def test_fast_gaussian_log_prob_and_entropy_match_torch():
    from lookahead_ppo.algorithm import gaussian_entropy, gaussian_log_prob
    from lookahead_ppo.modules import diag_gaussian

    torch.manual_seed(2)
    mu, log_std, x = torch.randn(6, 4), torch.randn(6, 4) * 0.5, torch.randn(6, 4)
    dist = diag_gaussian(mu, log_std)
    torch.testing.assert_close(gaussian_log_prob(x, mu, log_std), dist.log_prob(x))
    torch.testing.assert_close(gaussian_entropy(log_std), dist.entropy())


def test_rollout_log_probs_match_the_update_log_probs():
    from lookahead_ppo.algorithm import PPO, gaussian_log_prob
    from lookahead_ppo.config import PPOOptions
    from lookahead_ppo.modules import ActorCritic

    opts = PPOOptions(trunk_units=[8], init_std=0.7)
    ppo = PPO(ActorCritic(3, 2, opts), opts, torch.Generator().manual_seed(0))
    out = ppo.act(torch.randn(5, 3))
    torch.testing.assert_close(out.log_probs, gaussian_log_prob(out.actions, out.mu,
                                                                out.log_std))
