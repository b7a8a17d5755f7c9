"""The ``oracle`` dynamics plugin: PyBullet itself as the planner's model."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from lookahead_oracle.plugin import OracleDynamics, OracleModel
from lookahead_pybullet.options import PyBulletOptions
from lookahead_pybullet.plugin import PyBulletSimulator
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.contracts import TransitionOracle
from lookahead_cli.errors import UserError
from tests.fakes.hands import real_transitions

runner = CliRunner()
SIM = PyBulletSimulator()


def test_pybullet_offers_the_oracle_capability() -> None:
    assert isinstance(SIM, TransitionOracle)


def test_oracle_predicts_real_transitions_far_better_than_no_change() -> None:
    state, action, nxt = real_transitions(SIM, PyBulletOptions())
    oracle = SIM.make_oracle(PyBulletOptions())
    pred = oracle.next_states(state, action)
    oracle.close()
    layout = SIM.make_task(PyBulletOptions()).layout
    jv = layout.slice("joint_vel")
    err_oracle = np.sqrt(np.mean((pred - nxt) ** 2))
    err_still = np.sqrt(np.mean((state - nxt) ** 2))
    assert err_oracle < 0.1 * err_still, (err_oracle, err_still)
    # what the state holds is set exactly: the action's targets pull the joints the same way
    assert np.abs(pred[:, jv] - nxt[:, jv]).mean() < 0.05 * np.abs(nxt[:, jv]).mean()
    np.testing.assert_array_equal(pred[:, layout.slice("prev_action")], action)


def test_oracle_rows_are_independent_of_their_order() -> None:
    state, action, _ = real_transitions(SIM, PyBulletOptions(), steps=6)
    oracle = SIM.make_oracle(PyBulletOptions())
    forward = oracle.next_states(state, action)
    backward = oracle.next_states(state[::-1].copy(), action[::-1].copy())[::-1]
    oracle.close()
    np.testing.assert_allclose(forward, backward, atol=1e-5)


def test_model_round_trip_and_torch_interface(tmp_path) -> None:
    layout = SIM.make_task(PyBulletOptions()).layout
    model = OracleModel(layout, 17, "pybullet", {})
    state, action, _ = real_transitions(SIM, PyBulletOptions(), steps=2)
    pred = model.predict(torch.from_numpy(state), torch.from_numpy(action))
    assert pred.shape == state.shape and pred.dtype == torch.float32
    model.save(tmp_path / "m")
    again = OracleDynamics().load(tmp_path / "m", torch.device("cpu"))
    torch.testing.assert_close(again.predict(torch.from_numpy(state), torch.from_numpy(action)),
                               pred)
    model.close()
    again.close()


def test_a_simulator_without_an_oracle_and_a_wrong_layout_are_one_line_errors() -> None:
    layout = SIM.make_task(PyBulletOptions()).layout
    with pytest.raises(UserError, match="cannot serve as an oracle"):
        OracleModel(layout, 17, "gym", {}).predict(torch.zeros(1, 61), torch.zeros(1, 17))
    under = OracleModel(layout, 17, "pybullet", {"actuation": "under"})
    with pytest.raises(UserError, match="state layout"):
        under.predict(torch.zeros(1, 61), torch.zeros(1, 17))


def test_fit_dynamics_and_plan_eval_with_the_oracle(tmp_path) -> None:
    policy = tmp_path / "policy"
    result = runner.invoke(app, ["train-policy", "--object", "cube", "--steps", "64",
                                 "--num-envs", "2", "--set", "policy.options.trunk_units=[16]",
                                 "--set", "policy.options.horizon_length=32",
                                 "--set", "sim.options.task.max_episode_steps=16",
                                 "--run-dir", str(policy)])
    assert result.exit_code == 0, result.output
    model = tmp_path / "oracle"
    result = runner.invoke(app, ["fit-dynamics", "--dataset", str(policy / "transitions.h5"),
                                 "--dynamics", "oracle", "--run-dir", str(model), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["fit"]["simulator"] == "pybullet"
    assert report["test"]["rmse"] < 0.1 * report["baseline_no_change"]["test"]["rmse"]
    result = runner.invoke(app, ["plan-eval", "--policy-run", str(policy), "--dynamics-run",
                                 str(model), "--episodes", "1", "--num-envs", "1",
                                 "--trajectories", "4", "--horizon", "1", "--elites", "1",
                                 "--set", "sim.options.task.max_episode_steps=5",
                                 "--set", "timing_steps=0", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)["rows"]
    assert [r["method"] for r in rows] == ["ppo", "ppo-mpc"]
    assert all(r["episode_length"] == 5 for r in rows)


@pytest.mark.parametrize("text", ["{not json", '{"layout": [["a", 2]]}'])
def test_a_corrupt_oracle_model_is_a_one_line_error(tmp_path, text) -> None:
    (tmp_path / "oracle.json").write_text(text)
    with pytest.raises(UserError, match="not an oracle model"):
        OracleDynamics().load(tmp_path, torch.device("cpu"))
