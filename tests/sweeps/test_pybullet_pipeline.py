"""The sweeps on artifacts made by the real commands: train-policy and fit-dynamics on
the PyBullet hand at tiny scale, then ``generalize`` and ``benchmark cost`` on them."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lookahead_cli.cli import app

SHORT = "sim.options.task.max_episode_steps=8"


def run_json(*args: str) -> dict:
    result = CliRunner().invoke(app, list(args))
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A PPO run (64 steps, 8-step episodes) and an MLP fitted on its transitions."""
    root = tmp_path_factory.mktemp("real")
    run_json("train-policy", "--object", "cube", "--steps", "64", "--num-envs", "2",
             "--set", SHORT, "--run-dir", str(root / "ppo"), "--json")
    run_json("fit-dynamics", "--dataset", str(root / "ppo" / "transitions.h5"),
             "--epochs", "1", "--set", "dynamics.options.hidden_size=32",
             "--run-dir", str(root / "dyn"), "--json")
    return root / "ppo", root / "dyn"


def test_generalize_density_on_the_hand(tmp_path, trained):
    prun, drun = trained
    report = run_json("generalize", "--policy-run", str(prun), "--dynamics-run", str(drun),
                      "--density", "1,4", "--episodes", "1", "--num-envs", "1",
                      "--trajectories", "8", "--workers", "0", "--run-dir",
                      str(tmp_path / "gen"), "--json")
    assert [(r["density"], r["method"]) for r in report["rows"]] == [
        (1.0, "ppo"), (1.0, "ppo-mpc"), (4.0, "ppo"), (4.0, "ppo-mpc")]
    for row in report["rows"]:
        assert row["object"] == "cube" and row["actuation"] == "full"
        assert 1 <= row["episode_length"] <= 8
    cells = sorted((tmp_path / "gen" / "cells").glob("*.json"))
    densities = sorted(json.loads(c.read_text())["config"]["sim"]["options"]["density"]
                       for c in cells)
    assert densities == [1.0, 4.0]
    # the policy run's settings carry over into every cell
    config = json.loads(cells[0].read_text())["config"]
    assert config["sim"]["options"]["task"]["max_episode_steps"] == 8


def test_cost_on_the_hand(tmp_path, trained):
    prun, drun = trained
    report = run_json("benchmark", "cost", "--policy-run", str(prun), "--dynamics-run",
                      str(drun), "--horizon", "1", "--trajectories", "4,8", "--elites", "1",
                      "--episodes", "1", "--num-envs", "1", "--timing-steps", "2",
                      "--workers", "0", "--run-dir", str(tmp_path / "cost"), "--json")
    assert [(r["method"], r["trajectories"]) for r in report["rows"]] == [
        ("ppo", None), ("ppo-mpc", 4), ("ppo-mpc", 8)]
    assert all(r["seconds_per_step"] > 0 for r in report["rows"])
    assert any(r["pareto"] for r in report["rows"][1:])
    assert (tmp_path / "cost" / "cost.png").is_file()
