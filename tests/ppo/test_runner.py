"""The training loop on a fake environment: determinism, sink, resume, stop, divergence."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from lookahead_ppo.config import PPOOptions
from lookahead_ppo.plugin import PPOPlugin

from lookahead_cli.contracts import TrainContext
from lookahead_cli.errors import UserError
from tests.fakes.runner_envs import PointEnv

OPTS = dict(trunk_units=[16, 16], horizon_length=8, mini_epochs=2, num_minibatches=2,
            save_every=2, save_last_every=1, save_best_after=0)


class Recorder:
    """Collects transitions (as the dataset writer would) and metrics rows."""

    def __init__(self):
        self.batches = []
        self.rows = []

    def sink(self, *batch):
        self.batches.append([np.array(x, copy=True) for x in batch])

    def log(self, step, metrics):
        self.rows.append({"step": step, **metrics})


def _ctx(tmp_path, steps, rec, seed=0, resume=None, stop=lambda: False):
    return TrainContext(run_dir=tmp_path, total_steps=steps, device=torch.device("cpu"),
                        seed=seed, resume_from=resume, log=rec.log, should_stop=stop,
                        transition_sink=rec.sink)


def _train(tmp_path, steps=128, seed=0, resume=None, stop=lambda: False, env=None, **kw):
    rec = Recorder()
    torch.manual_seed(seed)
    env = env or PointEnv(num_envs=4)
    policy = PPOPlugin().train(env, PPOOptions(**{**OPTS, **kw}),
                               _ctx(tmp_path, steps, rec, seed, resume, stop))
    return policy, rec


def test_same_seed_twice_gives_identical_actions_and_rewards(tmp_path):
    p1, r1 = _train(tmp_path / "a", seed=7)
    p2, r2 = _train(tmp_path / "b", seed=7)
    assert len(r1.batches) == 128 // 4
    for b1, b2 in zip(r1.batches, r2.batches):
        for x1, x2 in zip(b1, b2):
            np.testing.assert_array_equal(x1, x2)
    obs = torch.randn(10, 6)
    torch.testing.assert_close(p1.act(obs, True), p2.act(obs, True), rtol=0, atol=0)
    _, r3 = _train(tmp_path / "c", seed=8)
    assert not np.array_equal(r1.batches[-1][1], r3.batches[-1][1])


def test_sink_gets_pre_reset_final_states_and_clipped_actions(tmp_path):
    _, rec = _train(tmp_path, steps=64)
    ends = 0
    for state, action, next_state, goal, _reward, term, trunc in rec.batches:
        assert state.shape == (4, 4) and action.shape == (4, 2) and goal.shape == (4, 2)
        assert np.abs(action).max() <= 1.0
        # the fake's dynamics: next position = position + 0.3 * action, next vel = action
        np.testing.assert_allclose(next_state[:, :2], state[:, :2] + 0.3 * action, atol=1e-6)
        np.testing.assert_allclose(next_state[:, 2:], action, atol=1e-6)
        ends += int((term | trunc).sum())
    assert ends >= 4  # time limits of 10 steps were hit


def test_metrics_rows_carry_the_global_step_and_episode_stats(tmp_path):
    _, rec = _train(tmp_path, steps=96)
    assert [r["step"] for r in rec.rows] == [32, 64, 96]
    last = rec.rows[-1]
    for key in ("episode_reward", "episode_length", "consecutive_successes", "kl",
                "learning_rate", "value_loss", "policy_loss", "steps_per_s",
                "mean_saturation"):
        assert key in last and np.isfinite(last[key])
    assert 0.0 <= last["mean_saturation"] <= 1.0
    assert last["episode_length"] <= 10


def test_checkpoints_periodic_last_best_and_pruning(tmp_path):
    _train(tmp_path, steps=32 * 8, keep_checkpoints=2)
    names = sorted(p.name for p in (tmp_path / "checkpoints").iterdir())
    assert "last" in names and "best" in names
    assert [n for n in names if n.startswith("step_")] == [
        "step_000000000192", "step_000000000256"]
    meta = json.loads((tmp_path / "checkpoints/last/trainer.json").read_text())
    assert meta["step"] == 256 and meta["iteration"] == 8
    pol = json.loads((tmp_path / "checkpoints/last/policy.json").read_text())
    assert len(pol["normalisers"]["obs_mean"]) == 6 and pol["normalisers"]["obs_count"] > 0
    loaded = PPOPlugin().load(tmp_path / "checkpoints/best", torch.device("cpu"))
    assert loaded.action_size == 2


def test_resume_continues_step_optimiser_schedule_and_rng(tmp_path):
    _train(tmp_path, steps=96)
    ck = tmp_path / "checkpoints/last"
    meta = json.loads((ck / "trainer.json").read_text())
    saved_lr = meta["learning_rate"]
    policy, rec = _train(tmp_path, steps=160, resume=ck)
    assert [r["step"] for r in rec.rows] == [128, 160]
    assert rec.rows[0]["iteration"] == 4
    # the resumed optimiser has Adam's step count from before, plus 2 iterations' updates
    runner_meta = json.loads((ck / "trainer.json").read_text())
    assert runner_meta["step"] == 160
    steps_state = runner_meta["optimizer"]["param_groups"][0]
    assert steps_state["lr"] == runner_meta["learning_rate"]
    from safetensors.torch import load_file
    adam = load_file(str(ck / "trainer.safetensors"))
    assert adam["optim.0.step"].item() == 5 * 2 * 2  # 5 iterations x 2 epochs x 2 batches
    assert saved_lr > 0


def test_a_resumed_run_is_bit_identical_to_an_uninterrupted_one(tmp_path):
    from safetensors.torch import load_file

    from tests.fakes.runner_envs import RowClockEnv

    # Episodes of exactly one rollout (8 steps), reset to a fixed state: the environment
    # stands at the checkpoint where a fresh reset puts it, so any learner state the
    # checkpoint misses (weights, normalisers, optimiser, learning rate, RNG, episode
    # statistics, best score) would make the two runs part.
    def env():
        return RowClockEnv(num_envs=4, max_episode_steps=8)

    whole, rec_whole = _train(tmp_path / "whole", steps=160, env=env())
    _train(tmp_path / "parts", steps=96, env=env())
    resumed, rec_resumed = _train(tmp_path / "parts", steps=160, env=env(),
                                  resume=tmp_path / "parts/checkpoints/last")
    assert resumed.trained_steps == whole.trained_steps == 160
    for key, value in whole.model.state_dict().items():
        assert torch.equal(value, resumed.model.state_dict()[key]), key
    # the resumed session's transitions are the uninterrupted run's last 64 steps
    assert len(rec_resumed.batches) == 16
    for b1, b2 in zip(rec_whole.batches[-16:], rec_resumed.batches, strict=True):
        for x1, x2 in zip(b1, b2, strict=True):
            np.testing.assert_array_equal(x1, x2)
    timing = {"steps_per_s", "sim_fraction", "wall_s"}
    for r1, r2 in zip(rec_whole.rows[-2:], rec_resumed.rows, strict=True):
        assert {k: v for k, v in r1.items() if k not in timing} == \
            {k: v for k, v in r2.items() if k not in timing}
    a = load_file(str(tmp_path / "whole/checkpoints/last/trainer.safetensors"))
    b = load_file(str(tmp_path / "parts/checkpoints/last/trainer.safetensors"))
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key


def test_resume_with_different_options_is_refused(tmp_path):
    _train(tmp_path, steps=32)
    with pytest.raises(UserError, match="differ"):
        _train(tmp_path, steps=64, resume=tmp_path / "checkpoints/last", horizon_length=4)


def test_stop_flag_saves_a_checkpoint_and_returns(tmp_path):
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > 20  # in the third rollout

    policy, rec = _train(tmp_path, steps=10_000, stop=stop)
    assert policy.status == "stopped"
    meta = json.loads((tmp_path / "checkpoints/last/trainer.json").read_text())
    assert meta["step"] == 64 and policy.trained_steps == 64


def test_non_finite_loss_stops_with_one_line_and_keeps_last_good_checkpoint(tmp_path):
    env = PointEnv(num_envs=4, nan_after=20)  # NaN rewards in the third rollout
    with pytest.raises(UserError) as err:
        _train(tmp_path, steps=1000, env=env)
    msg = str(err.value)
    assert "non-finite" in msg and "\n" not in msg
    assert "checkpoints/last (step 64)" in msg
    meta = json.loads((tmp_path / "checkpoints/last/trainer.json").read_text())
    assert meta["step"] == 64
    loaded = PPOPlugin().load(tmp_path / "checkpoints/last", torch.device("cpu"))
    assert torch.isfinite(loaded.act(torch.zeros(2, 6), True)).all()


def test_truncation_bootstraps_from_the_final_state_and_the_old_goal(tmp_path, monkeypatch):
    from lookahead_ppo import runner as runner_mod

    seen = []
    original = runner_mod.OnPolicyRunner._observe

    def spy(self, state, goal):
        seen.append((state.copy(), goal.copy()))
        return original(self, state, goal)

    monkeypatch.setattr(runner_mod.OnPolicyRunner, "_observe", spy)
    env = PointEnv(num_envs=2, max_episode_steps=3)
    rec = Recorder()
    PPOPlugin().train(env, PPOOptions(**{**OPTS, "horizon_length": 3}),
                      _ctx(tmp_path, 6, rec))
    # per step: observe(next) ; at the time limit also observe(final_state, old goal)
    state, action, next_state, goal, *_ = rec.batches[2]
    finals = [s for s, g in seen if s.shape[0] == 2 and np.allclose(s, next_state)
              and np.allclose(g, goal)]
    assert finals, "V(final observation) was not computed from final_state and old goal"


@pytest.mark.parametrize("groups", [1, 2, 3])
def test_grouped_stepping_keeps_every_row_in_order(tmp_path, groups):
    from tests.fakes.runner_envs import RowClockEnv

    env = RowClockEnv(num_envs=6, max_episode_steps=5)
    _, rec = _train(tmp_path, steps=6 * 8 * 2, env=env, step_groups=groups)
    assert len(rec.batches) == 16  # whole steps of all 6 rows, 8 a rollout, 2 rollouts
    assert env.calls == [g for _ in range(16) for g in range(groups)]
    rows = np.arange(6)
    for k, (state, action, next_state, goal, reward, term, trunc) in enumerate(rec.batches):
        clock = k % 5  # every row starts at t = 0 and is truncated after 5 steps
        np.testing.assert_array_equal(state[:, 0], rows)
        np.testing.assert_array_equal(state[:, 1], np.full(6, clock))
        np.testing.assert_array_equal(goal[:, 0], rows)
        np.testing.assert_array_equal(next_state[:, 1], np.full(6, clock + 1))
        np.testing.assert_array_equal(next_state[:, 2:], action)  # each row's own action
        np.testing.assert_allclose(reward, rows + (clock + 1) / 100, rtol=1e-6)
        np.testing.assert_array_equal(trunc, np.full(6, clock == 4))
        assert not term.any()


def test_grouped_stepping_stores_rewards_and_values_per_row(tmp_path):
    from lookahead_ppo.runner import OnPolicyRunner

    from tests.fakes.runner_envs import RowClockEnv

    env = RowClockEnv(num_envs=6, max_episode_steps=5)
    rec = Recorder()
    runner = OnPolicyRunner(env, PPOOptions(**{**OPTS, "step_groups": 2,
                                               "normalize_input": False}),
                            _ctx(tmp_path, 6 * 8, rec))
    assert runner.learn() == "finished"
    # what the policy saw and did, per row and step, is what that row's clock says
    obs = runner.storage.obs_n.numpy()
    np.testing.assert_array_equal(obs[:, :, 0], np.tile(np.arange(6), (8, 1)))
    np.testing.assert_array_equal(obs[:, :, 1], np.tile((np.arange(8) % 5)[:, None], (1, 6)))
    actions = runner.storage.actions.clamp(-1, 1).numpy()
    np.testing.assert_array_equal(actions, np.stack([b[1] for b in rec.batches]))
    scale = runner.opt.reward_scale
    stored = runner.storage.rewards.numpy()
    expected = np.stack([b[4] for b in rec.batches]) * scale
    np.testing.assert_allclose(stored, expected, rtol=1e-6)
    # time-limit bootstrapping: V(final observation) where a row was truncated, else 0
    trunc = runner.storage.truncated.numpy()
    finals = runner.storage.final_values.numpy()
    assert (finals[~trunc] == 0).all() and (finals[trunc] != 0).all()


@pytest.mark.parametrize("groups", [1, 2])
def test_observation_statistics_see_each_step_once(tmp_path, groups):
    from lookahead_ppo.runner import OnPolicyRunner

    from lookahead_cli.nn.normalizer import RunningNormalizer
    from tests.fakes.runner_envs import RowClockEnv

    env = RowClockEnv(num_envs=6, max_episode_steps=5)
    rec = Recorder()
    runner = OnPolicyRunner(env, PPOOptions(**{**OPTS, "step_groups": groups}),
                            _ctx(tmp_path, 6 * 8, rec))
    assert runner.learn() == "finished"
    # the statistics: the first reset's observations, then every observation acted on
    task = env.task
    first = task.observe(torch.from_numpy(rec.batches[0][0]), torch.from_numpy(
        rec.batches[0][3]))
    acted = torch.cat([task.observe(torch.from_numpy(b[0]), torch.from_numpy(b[3]))
                       for b in rec.batches])
    expected = RunningNormalizer(task.obs_size, clip=runner.opt.obs_clip)
    expected.update(first)
    expected.update(acted)
    for name, value in expected.state_dict().items():
        torch.testing.assert_close(runner.model.obs_norm.state_dict()[name], value)
