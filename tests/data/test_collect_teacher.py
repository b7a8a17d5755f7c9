"""``lookahead collect --dynamics-run``: the planner's actions into a dataset (the
simulator-backed teacher's path), end to end on the fake point plugins."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.data import TransitionDataset
from tests.fakes.point import write_dynamics_run, write_policy_run

runner = CliRunner()


def _collect(tmp_path, name, *extra):
    out = tmp_path / f"{name}.h5"
    result = runner.invoke(app, ["collect", "--transitions", "48", "--num-envs", "4",
                                 "--out", str(out), "--run-dir", str(tmp_path / name),
                                 "--seed", "2", "--json", *extra])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1]), out


def test_collect_with_a_planner_takes_the_planners_actions(tmp_path, fake_plugins):
    prun = write_policy_run(tmp_path / "policy", gain=0.15, std=0.6,
                            sim_options={"max_episode_steps": 12})
    drun = write_dynamics_run(tmp_path / "dyn")
    plain, plain_out = _collect(tmp_path, "plain", "--policy-run", str(prun))
    planned, planned_out = _collect(tmp_path, "planned", "--policy-run", str(prun),
                                    "--dynamics-run", str(drun), "--horizon", "2",
                                    "--trajectories", "32", "--elites", "2")
    assert plain["policy"] == "policy-run" and planned["policy"] == "planner"
    with TransitionDataset(planned_out) as ds:
        assert ds.attrs["sampling"] == "planner" and ds.attrs["planner"] == "lookahead"
        assert ds.attrs["planner_options"]["trajectories"] == 32
        assert ds.attrs["dynamics_plugin"] == "point-model"
        assert len(ds.attrs["dynamics_sha256"]) == 64
        planned_data = ds.read(0, ds.num_transitions, ["action", "reward"])
    with TransitionDataset(plain_out) as ds:
        plain_data = ds.read(0, ds.num_transitions, ["action", "reward"])
    assert np.abs(planned_data["action"]).max() <= 1.0
    # the planner, with the exact model, earns more than the weak policy it is guided by
    assert planned_data["reward"].mean() > plain_data["reward"].mean()
    manifest = json.loads((tmp_path / "planned" / "manifest.json").read_text())
    assert any(k.startswith("dynamics:") for k in manifest["inputs"])


def test_collect_with_a_planner_needs_a_policy(tmp_path, fake_plugins):
    drun = write_dynamics_run(tmp_path / "dyn")
    result = runner.invoke(app, ["collect", "--sim", "point", "--dynamics-run", str(drun),
                                 "--transitions", "8", "--run-dir", str(tmp_path / "r")])
    assert result.exit_code == 2
    assert "--policy-run" in result.output and len(result.output.strip().splitlines()) == 1
