"""plan-eval with the real ``ppo`` policy and ``mlp`` dynamics plugins on the point task.

The policy is trained for a few dozen steps and the model is untrained: this checks the
wiring (distributions, value units, normalisers, artifacts), not the numbers.
"""

from __future__ import annotations

import json

import pytest
import torch
import yaml
from typer.testing import CliRunner

from lookahead_cli import registry
from lookahead_cli.cli import app
from lookahead_cli.contracts import TrainContext
from tests.fakes.point import PointEnv, PointTask


def test_plan_eval_with_ppo_and_mlp_plugins(tmp_path, fake_plugins):
    ppo, mlp = registry.load("policy", "ppo"), registry.load("dynamics", "mlp")
    ppo_opts = ppo.Options(trunk_units=[16], horizon_length=8)
    prun = tmp_path / "policy"
    ctx = TrainContext(run_dir=prun, total_steps=32, device=torch.device("cpu"), seed=0,
                       resume_from=None, log=lambda step, metrics: None,
                       should_stop=lambda: False)
    ppo.train(PointEnv(4, max_episode_steps=10), ppo_opts, ctx).save(prun / "policy")
    (prun / "config.yaml").write_text(yaml.safe_dump({
        "sim": {"name": "point", "options": {"max_episode_steps": 8}},
        "policy": {"name": "ppo", "options": ppo_opts.model_dump(mode="json")}}))
    drun = tmp_path / "dyn"
    mlp_opts = mlp.Options(hidden_size=16, num_blocks=1)
    mlp.create(PointTask(2).layout, 2, mlp_opts, torch.device("cpu")).save(drun / "model")
    (drun / "config.yaml").write_text(yaml.safe_dump({
        "dynamics": {"name": "mlp", "options": mlp_opts.model_dump(mode="json")}}))
    result = CliRunner().invoke(app, [
        "plan-eval", "--policy-run", str(prun), "--dynamics-run", str(drun),
        "--trajectories", "16", "--episodes", "2", "--num-envs", "2",
        "--set", "timing_steps=2", "--run-dir", str(tmp_path / "eval"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert [r["method"] for r in report["rows"]] == ["ppo", "ppo-mpc"]
    assert report["settings"]["gamma_used"] == pytest.approx(ppo_opts.gamma)
    for row in report["rows"]:
        assert row["episodes"] == 2 and 1 <= row["episode_length"] <= 8
