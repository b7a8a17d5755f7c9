"""Tests of the template plugin: its task, its environment, its model, and the whole
lookahead pipeline driven through entry points only."""

from __future__ import annotations

import json

import numpy as np
import pytest
from lookahead_pointmass.sim import PointMassOptions, PointMassSimulator
from typer.testing import CliRunner

from lookahead_cli import registry
from lookahead_cli.cli import app
from lookahead_cli.plugin_check import SimCheckOptions, check_simulator

runner = CliRunner()


def test_entry_points_register_both_plugins():
    assert registry.find("simulator", "pointmass").distribution == "lookahead-pointmass"
    assert registry.find("dynamics", "linear").distribution == "lookahead-pointmass"
    assert isinstance(registry.load("simulator", "pointmass"), PointMassSimulator)


def test_the_simulator_keeps_its_contract():
    """`lookahead check`'s library function: reward equals task.reward through
    terminations and time-outs, final_state on autoreset, same seed same trajectories,
    shapes and dtypes. Run it on your own simulator first."""
    report = check_simulator(PointMassSimulator(), PointMassOptions(), SimCheckOptions())
    assert report.ok, report.lines()
    assert report.coverage["terminated"] > 0 and report.coverage["truncated"] > 0


def test_lookahead_check_passes_on_both_plugins():
    for args in (["check", "sim", "pointmass", "--set", "sim.options.damping=0.5"],
                 ["check", "dynamics", "linear", "--sim", "pointmass"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 0, (args, result.output)
        assert "every check passed" in result.stdout


def test_new_episodes_start_at_rest():
    env = PointMassSimulator().make_env(PointMassOptions(), num_envs=5, seed=3)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(250):
        res = env.step(rng.uniform(-1, 1, (5, 2)).astype(np.float32))
        done = res.terminated | res.truncated
        assert (res.state[done, 2:4] == 0).all()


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
    layout = json.loads((root / "dyn" / "layout.json").read_text())  # names, not sizes only
    assert [c["name"] for c in layout["layout"]["components"]] == ["pos", "vel",
                                                                   "prev_action"]
    manifest = json.loads((root / "dyn" / "manifest.json").read_text())
    assert manifest["plugins"]["dynamics"]["distribution"] == "lookahead-pointmass"
