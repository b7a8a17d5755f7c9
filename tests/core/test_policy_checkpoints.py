"""``--policy-run RUN/checkpoints/NAME``: any checkpoint of a run (also of one still
training) stands for a policy run, with that run's config; errors stay one line."""

from __future__ import annotations

import json
import shutil

import torch
from typer.testing import CliRunner

from lookahead_cli.artifacts import load_policy_run, locate_policy
from lookahead_cli.cli import app

runner = CliRunner()

GYM = ["--sim", "gym", "--set", "policy.options.trunk_units=[16,16]",
       "--set", "policy.options.horizon_length=16", "--num-envs", "2",
       "--set", "sim.options.max_episode_steps=50", "--set", "keep_transitions=false",
       "--set", "policy.options.save_every=1", "--device", "cpu"]


def _train(tmp_path):
    run = tmp_path / "run"
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "64", "--run-dir", str(run)])
    assert result.exit_code == 0, result.output
    return run


def test_a_checkpoint_is_a_policy_run_with_its_runs_config(tmp_path):
    run = _train(tmp_path)
    step = sorted((run / "checkpoints").glob("step_*"))[0]
    assert locate_policy(run) == (run, run / "policy")
    assert locate_policy(step) == (run, step)
    loaded = load_policy_run(step, torch.device("cpu"))
    assert loaded.path == run and loaded.weights == step and loaded.sim.name == "gym"
    # a run still training has no policy/ yet: its checkpoints still work
    unfinished = tmp_path / "unfinished"
    shutil.copytree(run, unfinished)
    shutil.rmtree(unfinished / "policy")
    out = tmp_path / "col"
    last = unfinished / "checkpoints" / "last"
    result = runner.invoke(app, ["collect", "--policy-run", str(last), "--transitions", "40",
                                 "--num-envs", "2", "--device", "cpu", "--run-dir", str(out)])
    assert result.exit_code == 0, result.output
    inputs = json.loads((out / "manifest.json").read_text())["inputs"]
    assert any(k.endswith("checkpoints/last") for k in inputs), inputs
    # the run directory itself is not a finished run: one line says so
    result = runner.invoke(app, ["collect", "--policy-run", str(unfinished),
                                 "--transitions", "40", "--device", "cpu",
                                 "--run-dir", str(tmp_path / "col2")])
    assert result.exit_code != 0 and "is not a finished run (no policy)" in result.output
