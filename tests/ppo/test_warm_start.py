"""Warm starts (``train-policy --init-from``): a fresh run begins from another run's
networks and normalisers under its own options; mismatches are one-line errors."""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from lookahead_ppo.checkpoint import read_policy
from lookahead_ppo.config import PPOOptions
from lookahead_ppo.plugin import PPOPlugin
from lookahead_ppo.runner import OnPolicyRunner
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.contracts import TrainContext
from lookahead_cli.errors import UserError
from tests.fakes.runner_envs import PointEnv

runner = CliRunner()


def _ctx(run_dir, steps, init_from=None):
    return TrainContext(run_dir=run_dir, total_steps=steps, device=torch.device("cpu"),
                        seed=0, resume_from=None, log=lambda s, m: None,
                        should_stop=lambda: False, init_from=init_from)


def _same(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_a_warm_start_copies_weights_and_normalisers_but_not_the_optimiser(tmp_path):
    opts = PPOOptions(trunk_units=[16, 16], horizon_length=8, mini_epochs=2,
                      num_minibatches=2, learning_rate=3e-4, lr_schedule="fixed")
    source = PPOPlugin().train(PointEnv(num_envs=4), opts, _ctx(tmp_path / "a", 64))
    source.save(tmp_path / "a" / "policy")
    other = opts.model_copy(update={"learning_rate": 1e-3, "bounds_loss_coef": 0.1})
    fresh = OnPolicyRunner(PointEnv(num_envs=4), other, _ctx(tmp_path / "b", 64))
    assert not _same(fresh.model, source.model)
    fresh.warm_start(tmp_path / "a" / "policy")
    assert _same(fresh.model, source.model)  # includes the observation normaliser
    assert float(fresh.model.obs_norm.count) == float(source.model.obs_norm.count) > 0
    assert fresh.step == 0 and fresh.ppo.lr == pytest.approx(1e-3)
    assert all(not s for s in fresh.ppo.optimizer.state.values())


def test_a_warm_started_run_trains_on_from_the_source(tmp_path):
    opts = PPOOptions(trunk_units=[16, 16], horizon_length=8, mini_epochs=1,
                      num_minibatches=1)
    source = PPOPlugin().train(PointEnv(num_envs=4), opts, _ctx(tmp_path / "a", 64))
    source.save(tmp_path / "a" / "policy")
    tuned = PPOPlugin().train(PointEnv(num_envs=4), opts,
                              _ctx(tmp_path / "b", 32, tmp_path / "a" / "policy"))
    # one update from the source's weights: close to them, not equal, far from a fresh net
    scratch = PPOPlugin().train(PointEnv(num_envs=4), opts, _ctx(tmp_path / "c", 32))
    def gap(x, y):
        return sum(float((p - q).detach().abs().sum()) for p, q in
                   zip(x.model.parameters(), y.model.parameters(), strict=True))
    assert 0 < gap(tuned, source) < gap(scratch, source)


def test_networks_of_another_size_are_refused_in_one_line(tmp_path):
    opts = PPOOptions(trunk_units=[16, 16], horizon_length=8)
    PPOPlugin().train(PointEnv(num_envs=4), opts, _ctx(tmp_path / "a", 32)).save(
        tmp_path / "a" / "policy")
    wider = OnPolicyRunner(PointEnv(num_envs=4), opts.model_copy(update={"trunk_units": [32, 16]}),
                           _ctx(tmp_path / "b", 32))
    with pytest.raises(UserError, match="init_from: the networks in .* differ") as info:
        wider.warm_start(tmp_path / "a" / "policy")
    assert "\n" not in str(info.value)


GYM = ["--sim", "gym", "--set", "policy.options.trunk_units=[16,16]",
       "--set", "policy.options.horizon_length=16", "--num-envs", "2",
       "--set", "sim.options.max_episode_steps=50", "--set", "keep_transitions=false",
       "--device", "cpu"]


def test_train_policy_init_from_end_to_end(tmp_path):
    first = tmp_path / "first"
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "64",
                                 "--run-dir", str(first), "--json"])
    assert result.exit_code == 0, result.output
    second = tmp_path / "second"
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "32", "--init-from",
                                 str(first), "--set", "policy.options.learning_rate=0.001",
                                 "--run-dir", str(second), "--json"])
    assert result.exit_code == 0, result.output
    manifest = json.loads((second / "manifest.json").read_text())
    assert any(k.startswith("init_from:") and k.endswith("policy")
               for k in manifest["inputs"]), manifest["inputs"]
    model, _opts, _meta = read_policy(second / "policy", torch.device("cpu"))
    # the normaliser continued from the first run's count (a fresh run would start at 0)
    before, _o, _m = read_policy(first / "policy", torch.device("cpu"))
    assert float(model.obs_norm.count) > float(before.obs_norm.count)
    # resuming the warm-started run needs its own checkpoint only, not the source
    moved = tmp_path / "first-moved"
    first.rename(moved)
    result = runner.invoke(app, ["train-policy", "--resume", str(second), "--steps", "64",
                                 "--json"])
    assert result.exit_code == 0, result.output
    moved.rename(first)
    # a checkpoint directory works too
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "32", "--init-from",
                                 str(first / "checkpoints" / "last"),
                                 "--run-dir", str(tmp_path / "third"), "--json"])
    assert result.exit_code == 0, result.output


def test_init_from_errors_are_one_line(tmp_path):
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "32", "--init-from",
                                 str(tmp_path / "nowhere"), "--run-dir", str(tmp_path / "r")])
    assert result.exit_code != 0
    assert "init_from:" in result.output and "is not a directory" in result.output
    first = tmp_path / "first"
    assert runner.invoke(app, ["train-policy", *GYM, "--steps", "32",
                               "--run-dir", str(first)]).exit_code == 0
    # the gym plugin's Pendulum with another state layout: an obs-size mismatch
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "32", "--init-from",
                                 str(first), "--set", "policy.options.trunk_units=[8]",
                                 "--run-dir", str(tmp_path / "w")])
    assert result.exit_code != 0
    assert "init_from: the networks" in result.output
    # a run whose recorded layout is another simulator's: refused before training
    odd = tmp_path / "odd"
    shutil.copytree(first, odd)
    layout = json.loads((odd / "layout.json").read_text())
    layout["layout"]["components"][0]["name"] = "joint_pos"
    (odd / "layout.json").write_text(json.dumps(layout))
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "32", "--init-from",
                                 str(odd), "--run-dir", str(tmp_path / "o")])
    assert result.exit_code != 0
    assert "layout of init_from run" in result.output
    assert not (tmp_path / "o").exists()
