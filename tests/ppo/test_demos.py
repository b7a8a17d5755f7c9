"""Behaviour cloning from demonstrations (``train-policy --demos``): the maths, the
runner, and the command end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from lookahead_ppo.config import PPOOptions
from lookahead_ppo.demos import DemoSet, cloning_loss, cloning_weight, pretrain
from lookahead_ppo.modules import ActorCritic
from lookahead_ppo.plugin import PPOPlugin
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.contracts import Demonstrations, TrainContext
from tests.fakes.point import PointTask
from tests.fakes.runner_envs import PointEnv

runner = CliRunner()


def teacher_demos(rows: int = 2048, seed: int = 0) -> Demonstrations:
    """A proportional controller's actions on random points: a = clip(2 (goal - pos))."""
    rng = np.random.default_rng(seed)
    state = np.zeros((rows, 4), np.float32)
    state[:, :2] = rng.uniform(-1, 1, (rows, 2))
    goal = rng.uniform(-1, 1, (rows, 2)).astype(np.float32)
    action = np.clip(2.0 * (goal - state[:, :2]), -1, 1).astype(np.float32)
    return Demonstrations(state, goal, action, "teacher")


def test_the_cloning_weight_decays_geometrically():
    opts = PPOOptions(bc_coef=0.5, bc_decay=0.9)
    assert cloning_weight(opts, 0) == 0.5
    assert cloning_weight(opts, 3) == pytest.approx(0.5 * 0.9 ** 3)
    assert cloning_weight(PPOOptions(bc_decay=1.0), 1000) == PPOOptions().bc_coef


def test_pretraining_fits_the_teachers_actions_and_pulls_the_std():
    task, opts = PointTask(), PPOOptions(trunk_units=[32, 32], bc_pretrain_epochs=40,
                                         bc_batch_size=256, learning_rate=3e-3,
                                         bc_pretrain_std=0.3)
    torch.manual_seed(0)
    model = ActorCritic(task.obs_size, task.action_size, opts)
    demos = DemoSet(teacher_demos(), task, torch.device("cpu"))
    held_out = DemoSet(teacher_demos(512, seed=1), task, torch.device("cpu"))
    with torch.no_grad():
        before = float(cloning_loss(model, held_out.obs, held_out.action))
    out = pretrain(model, demos, opts, torch.Generator().manual_seed(0))
    with torch.no_grad():
        after = float(cloning_loss(model, held_out.obs, held_out.action))
    assert out["bc_pretrain_loss"] < 0.2 * out["bc_pretrain_first_loss"]
    assert after < 0.1 * before, (before, after)
    with torch.no_grad():
        std = model(model.normalize_obs(held_out.obs))[1].exp()
    assert 0.2 < float(std.mean()) < 0.45  # from init_std 1 towards 0.3
    # the observation normaliser saw the demonstrations
    assert float(model.obs_norm.count) >= len(demos)


def _ctx(tmp_path, steps, rows, demos):
    return TrainContext(run_dir=tmp_path, total_steps=steps, device=torch.device("cpu"),
                        seed=0, resume_from=None, log=lambda s, m: rows.append({"step": s, **m}),
                        should_stop=lambda: False, demonstrations=demos)


def test_the_runner_pretrains_then_adds_a_decaying_cloning_term(tmp_path):
    rows: list[dict] = []
    opts = PPOOptions(trunk_units=[16, 16], horizon_length=8, mini_epochs=2,
                      num_minibatches=2, bc_pretrain_epochs=5, bc_coef=0.5, bc_decay=0.5,
                      bc_batch_size=64)
    PPOPlugin().train(PointEnv(num_envs=4), opts, _ctx(tmp_path, 96, rows, teacher_demos(256)))
    assert rows[0]["step"] == 0 and rows[0]["demonstrations"] == 256.0
    assert rows[0]["bc_pretrain_loss"] < rows[0]["bc_pretrain_first_loss"]
    weights = [r["bc_weight"] for r in rows[1:]]
    assert weights == pytest.approx([0.5 * 0.5 ** i for i in range(len(weights))])
    assert all(np.isfinite(r["bc_loss"]) for r in rows[1:])
    # without demonstrations: no cloning metrics at all
    plain: list[dict] = []
    PPOPlugin().train(PointEnv(num_envs=4), opts, _ctx(tmp_path / "p", 64, plain, None))
    assert not any("bc_loss" in r or "bc_pretrain_loss" in r for r in plain)


GYM = ["--sim", "gym", "--set", "policy.options.trunk_units=[16,16]",
       "--set", "policy.options.horizon_length=16", "--num-envs", "2",
       "--set", "sim.options.max_episode_steps=50", "--set", "keep_transitions=false",
       "--device", "cpu"]


def _collect(sim: str, out, tmp_path, *extra: str):
    result = runner.invoke(app, ["collect", "--sim", sim, "--transitions", "200",
                                 "--num-envs", "2", "--out", str(out), "--run-dir",
                                 str(tmp_path / f"col-{sim}"), "--device", "cpu", *extra])
    assert result.exit_code == 0, result.output


def test_train_policy_with_demos_end_to_end(tmp_path):
    demos = tmp_path / "demos.h5"
    _collect("gym", demos, tmp_path, "--set", "sim.options.max_episode_steps=50")
    run = tmp_path / "run"
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "64", "--demos",
                                 str(demos), "--set", "policy.options.bc_pretrain_epochs=3",
                                 "--run-dir", str(run), "--json"])
    assert result.exit_code == 0, result.output
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    assert rows[0]["step"] == 0 and rows[0]["demonstrations"] == 200.0
    assert "bc_loss" in rows[1] and rows[1]["bc_weight"] == PPOOptions().bc_coef
    manifest = json.loads((run / "manifest.json").read_text())
    assert any(key.startswith("demos:") for key in manifest["inputs"]), manifest["inputs"]
