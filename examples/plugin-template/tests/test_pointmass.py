"""Tests of the template plugin: its task, its environment, its model, and the whole
lookahead pipeline driven through entry points only."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from lookahead_pointmass.sim import PointMassOptions, PointMassSimulator
from typer.testing import CliRunner

from lookahead_cli import registry
from lookahead_cli.cli import app

runner = CliRunner()


def test_entry_points_register_both_plugins():
    assert registry.find("simulator", "pointmass").distribution == "lookahead-pointmass"
    assert registry.find("dynamics", "linear").distribution == "lookahead-pointmass"
    assert isinstance(registry.load("simulator", "pointmass"), PointMassSimulator)


def test_env_reward_equals_task_reward_and_autoreset():
    env = PointMassSimulator().make_env(PointMassOptions(), num_envs=5, seed=3)
    state, goal = env.reset(seed=3)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(250):
        action = rng.uniform(-1, 1, (5, 2)).astype(np.float32)
        res = env.step(action)
        expect = env.task.reward(torch.from_numpy(state), torch.from_numpy(action),
                                 torch.from_numpy(res.info["final_state"]),
                                 torch.from_numpy(goal)).numpy()
        np.testing.assert_allclose(res.reward, expect, atol=1e-5)
        done = res.terminated | res.truncated
        ended += int(done.sum())
        assert np.isnan(res.info["episode_return"][~done]).all()
        assert (res.state[done, 2:4] == 0).all()  # new episodes start at rest
        state, goal = res.state, res.goal
    assert ended >= 5


def test_same_seed_same_trajectory():
    def rollout():
        env = PointMassSimulator().make_env(PointMassOptions(), num_envs=3, seed=9)
        s, _ = env.reset(seed=9)
        out = [s]
        for t in range(30):
            out.append(env.step(np.full((3, 2), np.sin(t), np.float32)).state)
        return np.stack(out)

    np.testing.assert_array_equal(rollout(), rollout())


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    root = tmp_path_factory.mktemp("pointmass")
    steps = [
        ["train-policy", "--sim", "pointmass", "--steps", "1024", "--num-envs", "8",
         "--run-dir", str(root / "ppo")],
        ["collect", "--policy-run", str(root / "ppo"), "--transitions", "3000",
         "--num-envs", "8", "--out", str(root / "data.h5"), "--run-dir", str(root / "col")],
        ["fit-dynamics", "--dataset", str(root / "data.h5"), "--dynamics", "linear",
         "--run-dir", str(root / "dyn")],
        ["plan-eval", "--policy-run", str(root / "ppo"), "--dynamics-run", str(root / "dyn"),
         "--episodes", "2", "--num-envs", "2", "--trajectories", "32",
         "--run-dir", str(root / "pe")],
    ]
    reports = {}
    for cmd in steps:
        result = runner.invoke(app, [*cmd, "--json"])
        assert result.exit_code == 0, (cmd, result.output)
        reports[cmd[0]] = json.loads(result.stdout)
    return root, reports


def test_plugins_table_lists_the_template():
    result = runner.invoke(app, ["plugins", "--json"])
    rows = {(r["group"], r["name"]): r for r in json.loads(result.stdout)["plugins"]}
    assert rows[("lookahead.simulators", "pointmass")]["status"] == "ok"
    assert rows[("lookahead.dynamics", "linear")]["distribution"] == "lookahead-pointmass"


def test_pipeline_runs_on_the_template(pipeline):
    root, reports = pipeline
    assert (root / "ppo" / "policy").is_dir()
    assert reports["collect"]["transitions"] == 3000
    # The point mass is linear, so the linear model predicts it almost exactly.
    assert reports["fit-dynamics"]["open_loop"]["1"]["rmse"] < 1e-4
    methods = [row["method"] for row in reports["plan-eval"]["rows"]]
    assert methods == ["ppo", "ppo-mpc"]
    manifest = json.loads((root / "dyn" / "manifest.json").read_text())
    assert manifest["plugins"]["dynamics"]["distribution"] == "lookahead-pointmass"
