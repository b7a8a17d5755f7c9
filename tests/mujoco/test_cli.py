"""``--sim mujoco`` through the CLI end to end, tiny scale."""

from __future__ import annotations

import json

import torch
from lookahead_ppo.plugin import PPOPlugin
from typer.testing import CliRunner

from lookahead_cli.cli import app

runner = CliRunner()


def _json(result) -> dict:
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_plugins_mujoco_shows_every_option_with_a_description() -> None:
    report = _json(runner.invoke(app, ["plugins", "mujoco", "--json"]))
    rows = {r["option"]: r for r in report["options"]}
    for name in ("object", "actuation", "density", "size", "num_workers", "timestep",
                 "substeps", "integrator", "solver", "cone", "armature", "position_kp",
                 "position_kv", "wrist_kp", "tendon_stiffness", "friction",
                 "task.fall_distance", "task.max_episode_steps"):
        assert name in rows, name
    assert all(r["description"] for r in rows.values())
    assert rows["cone"]["default"] == "elliptic" and rows["substeps"]["default"] == 4


def test_benchmark_sim_runs_on_mujoco() -> None:
    report = _json(runner.invoke(app, [
        "benchmark", "sim", "--sim", "mujoco", "--json", "--envs", "2", "--steps", "4",
        "--repeats", "1", "--set", "warmup=1"]))
    assert report["simulator"] == "mujoco"
    for key in ("raw_steps_per_s", "env_steps_per_s_1_worker", "env_steps_per_s_2_workers"):
        assert report[key] > 0, key


def test_train_policy_on_the_mujoco_hand_tiny(tmp_path) -> None:
    from lookahead_cli.data.reader import TransitionDataset

    run = tmp_path / "run"
    report = _json(runner.invoke(app, [
        "train-policy", "--sim", "mujoco", "--object", "egg", "--actuation", "under",
        "--num-envs", "2", "--steps", "128", "--run-dir", str(run), "--json",
        "--set", "policy.options.horizon_length=32", "--set", "policy.options.trunk_units=[32]"]))
    assert report["status"] == "finished" and report["steps"] == 128
    policy = PPOPlugin().load(run / "policy", torch.device("cpu"))
    assert policy.action_size == 6
    with TransitionDataset(run / "transitions.h5") as ds:
        assert ds.layout.size == 50 and ds.attrs["actuation"] == "under"
        assert ds.attrs["num_transitions"] == 128


def test_bad_mujoco_option_is_one_line() -> None:
    result = runner.invoke(app, ["benchmark", "sim", "--sim", "mujoco",
                                 "--set", "sim.options.cone=round"])
    assert result.exit_code == 2
    assert "cone" in result.output and "Traceback" not in result.output
