"""Net surgery onto a larger observation and action (``lookahead_ppo.widen``): the
widened networks compute what the source did on the entries they share."""

from __future__ import annotations

import pytest
import torch
from lookahead_ppo.config import PPOOptions
from lookahead_ppo.modules import ActorCritic
from lookahead_ppo.widen import widen


def _trained_looking(obs: int, act: int, options: PPOOptions) -> ActorCritic:
    torch.manual_seed(0)
    model = ActorCritic(obs, act, options)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.3 * torch.randn_like(p))
        model.obs_norm.mean.copy_(torch.randn(obs, dtype=torch.float64))
        model.obs_norm.var.copy_(torch.rand(obs, dtype=torch.float64) + 0.5)
        model.obs_norm.count.fill_(100.0)
    return model.eval()


@pytest.mark.parametrize("std_mode,value_network", [("head", "shared"), ("parameter", "separate")])
def test_widened_networks_act_as_the_source_on_shared_entries(std_mode, value_network) -> None:
    options = PPOOptions(trunk_units=[16, 8], std_mode=std_mode, value_network=value_network)
    old = _trained_looking(5, 2, options)
    obs_map = [0, 1, None, 2, 3, None, 4]  # two inputs inserted
    act_map = [0, 1, None]  # one action appended
    new = widen(old, options, obs_map, act_map)
    x_old = torch.randn(6, 5)
    x_new = torch.zeros(6, 7)
    x_new[:, [0, 1, 3, 4, 6]] = x_old
    x_new[:, [2, 5]] = 10.0 * torch.randn(6, 2)  # whatever the new inputs hold
    with torch.no_grad():
        mu_a, log_std_a, v_a = old(old.normalize_obs(x_old))
        mu_b, log_std_b, v_b = new(new.normalize_obs(x_new))
    torch.testing.assert_close(mu_b[:, :2], mu_a)
    torch.testing.assert_close(log_std_b[:, :2], log_std_a)
    torch.testing.assert_close(v_b, v_a)
    assert torch.all(mu_b[:, 2] == 0.0)  # the new joint starts at mid-range
    # the new action's std: the old actions' average (their std biases or parameters)
    old_std = old.std_head[-1].bias if std_mode == "head" else old.log_std
    expected = old_std.mean().clamp(options.min_log_std, options.max_log_std)
    torch.testing.assert_close(log_std_b[:, 2], expected.expand(6))
    assert float(new.obs_norm.var[2]) == 1.0 and float(new.obs_norm.mean[5]) == 0.0


def test_a_mapping_that_drops_or_repeats_an_old_entry_is_refused() -> None:
    options = PPOOptions(trunk_units=[8])
    old = ActorCritic(3, 1, options)
    with pytest.raises(ValueError, match="observation mapping"):
        widen(old, options, [0, 1, None], [0])
    with pytest.raises(ValueError, match="action mapping"):
        widen(old, options, [0, 1, 2], [0, 0])


@pytest.mark.parametrize("std_mode,value_network", [("head", "shared"), ("parameter", "separate")])
def test_wider_hidden_layers_compute_what_the_source_did(std_mode, value_network) -> None:
    small = PPOOptions(trunk_units=[16, 8], head_units=[4], std_mode=std_mode,
                       value_network=value_network, critic_units=[6])
    large = small.model_copy(update={"trunk_units": [32, 24], "head_units": [8],
                                     "critic_units": [12]})
    old = _trained_looking(5, 3, small)
    new = widen(old, small, list(range(5)), list(range(3)), large)
    assert new.trunk[0].weight.shape == (32, 5) and new.trunk[2].weight.shape == (24, 32)
    x = 3.0 * torch.randn(64, 5)
    with torch.no_grad():
        a = old(old.normalize_obs(x))
        b = new(new.normalize_obs(x))
        # the new units compute something: not zero, so PPO's gradient reaches them
        hidden = new.trunk(new.normalize_obs(x))
    for u, v in zip(a, b):
        torch.testing.assert_close(v, u)
    assert float(hidden[:, 8:].abs().mean()) > 1e-3
    # one backward pass reaches the new units' outgoing weights
    mu, _log_std, value = new(new.normalize_obs(x))
    (mu.square().sum() + value.square().sum()).backward()
    assert float(new.mu_head[0].weight.grad[:, 8:].abs().sum()) > 0.0


def test_a_narrower_or_deeper_network_is_refused() -> None:
    small = PPOOptions(trunk_units=[16, 8])
    old = ActorCritic(3, 1, small)
    for units in ([8, 8], [16, 8, 8]):
        with pytest.raises(ValueError, match="trunk_units"):
            widen(old, small, [0, 1, 2], [0], small.model_copy(update={"trunk_units": units}))


@pytest.mark.parametrize("std_mode,value_network", [("head", "shared"), ("parameter", "separate")])
def test_a_narrowed_policy_acts_as_the_source_with_the_dropped_inputs_held(
        std_mode, value_network) -> None:
    from lookahead_ppo.widen import narrow
    options = PPOOptions(trunk_units=[16, 8], std_mode=std_mode, value_network=value_network)
    old = _trained_looking(7, 3, options)
    keep = [0, 1, 3, 4, 6]  # entries 2 and 5 dropped: held at 0.7 and -1.2
    held = torch.zeros(7)
    held[2], held[5] = 0.7, -1.2
    new = narrow(old, options, keep, [0, 1], held)
    x = torch.randn(6, 7)
    x[:, 2], x[:, 5] = 0.7, -1.2
    with torch.no_grad():
        mu_a, log_std_a, v_a = old(old.normalize_obs(x))
        mu_b, log_std_b, v_b = new(new.normalize_obs(x[:, keep]))
    torch.testing.assert_close(mu_b, mu_a[:, :2])
    torch.testing.assert_close(log_std_b, log_std_a[:, :2])
    torch.testing.assert_close(v_b, v_a)
    with pytest.raises(ValueError, match="observation"):
        narrow(old, options, [0, 0, 1], [0], held)
