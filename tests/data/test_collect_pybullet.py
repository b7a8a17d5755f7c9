"""collect (random actions) -> fit-dynamics on the real PyBullet hand, at tiny scale."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.data import TransitionDataset


def test_collect_random_then_fit(tmp_path):
    runner = CliRunner()
    out = tmp_path / "cube.h5"
    result = runner.invoke(app, ["collect", "--sim", "pybullet", "--object", "cube",
                                 "--transitions", "96", "--num-envs", "3", "--out", str(out),
                                 "--run-dir", str(tmp_path / "collect"), "--json"])
    assert result.exit_code == 0, result.output
    with TransitionDataset(out) as ds:
        assert ds.num_transitions == 96 and ds.attrs["object"] == "cube"
        assert ds.layout.size == 61 and ds.action_size == 17  # the paper's state
        data = ds.read(0, 96, ["action", "next_state"])
        # the next state's previous-action part is the applied action
        pa = ds.layout.slice("prev_action")
        np.testing.assert_allclose(data["next_state"][:, pa], data["action"], atol=1e-6)
        q = data["next_state"][:, ds.layout.slice("object_quat")]
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-4)
    result = runner.invoke(app, ["fit-dynamics", "--dataset", str(out), "--dynamics", "modular",
                                 "--epochs", "2", "--set", "dynamics.options.hidden_size=32",
                                 "--set", "tensorboard=false", "--set", "split.val=0.34",
                                 "--set", "split.test=0.33",
                                 "--run-dir", str(tmp_path / "fit"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["dataset"]["simulator_check"] == "matches simulator 'pybullet'"
    assert report["test"]["mae"]["joint_pos"] > 0 and report["paper"]["test"] == 0.1415
