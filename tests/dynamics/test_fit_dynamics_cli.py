"""``lookahead fit-dynamics`` end to end on a small synthetic dataset."""

from __future__ import annotations

import json

import pytest
import torch
from typer.testing import CliRunner

from lookahead_cli.artifacts import load_dynamics_run
from lookahead_cli.cli import app
from lookahead_cli.data import TransitionDataset
from lookahead_cli.data.synthetic import TINY_LAYOUT, LinearSystem, write_linear_dataset

runner = CliRunner()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    path = tmp_path_factory.mktemp("fitcli") / "tiny.h5"
    write_linear_dataset(path, LinearSystem.random(TINY_LAYOUT, 2, seed=5), steps=250,
                         num_envs=4, max_episode_steps=40,
                         attrs={"object": "cube", "actuation": "full", "control_dt": 0.05})
    return path


@pytest.mark.parametrize("dynamics", ["mlp", "modular"])
def test_fit_dynamics_end_to_end(dataset, dynamics, tmp_path):
    run = tmp_path / "run"
    args = ["fit-dynamics", "--dataset", str(dataset), "--dynamics", dynamics,
            "--epochs", "3", "--set", "dynamics.options.hidden_size=32",
            "--set", "tensorboard=false", "--run-dir", str(run), "--seed", "1"]
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["dynamics"] == dynamics and report["fit"]["epochs"] == 3
    for split in ("train", "test"):
        assert 0 < report[split]["rmse"] < 10
    assert set(report["open_loop"]) == {"1", "2", "5", "20"}
    assert report["open_loop"]["1"]["rmse"] == pytest.approx(report["test"]["rmse"], rel=0.5)
    assert report["open_loop"]["20"]["rmse"] > report["open_loop"]["1"]["rmse"]
    assert report["units"]["joint_pos"] == "rad"
    assert report["paper"]["test"] == 0.1415  # the cube, fully actuated row
    for name in ("model/model.safetensors", "model/model.json", "dataset.json",
                 "trajectory.png", "report.md", "metrics.jsonl", "checkpoints/best/model.json",
                 "checkpoints/last/model.json", "config.yaml", "manifest.json"):
        assert (run / name).exists(), name
    assert (run / "trajectory.png").read_bytes()[:4] == b"\x89PNG"
    md = (run / "report.md").read_text()
    assert "| this run |" in md and "| paper (full cube) |" in md
    assert "| no change (baseline) |" in md
    assert report["baseline_no_change"]["test"]["rmse"] > 0
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2, 3]
    attrs = json.loads((run / "dataset.json").read_text())
    assert attrs["layout"] == TINY_LAYOUT.to_dict() and len(attrs["sha256"]) == 64
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "finished" and any(k.startswith("dataset:")
                                                    for k in manifest["inputs"])
    # what later commands load: the same predictions as the report's model
    loaded = load_dynamics_run(run, torch.device("cpu"))
    with TransitionDataset(dataset) as ds:
        batch = ds.read(0, 50)
    pred = loaded.model.predict(torch.from_numpy(batch["state"]),
                                torch.from_numpy(batch["action"]))
    assert pred.shape == (50, TINY_LAYOUT.size) and loaded.dataset_attrs["object"] == "cube"
    # the run directory is not reused without --force
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "--force" in again.output
    assert runner.invoke(app, [*args, "--force", "--json"]).exit_code == 0


def test_fit_dynamics_needs_a_dataset(tmp_path):
    result = runner.invoke(app, ["fit-dynamics", "--run-dir", str(tmp_path / "r")])
    assert result.exit_code == 2 and "--dataset is required" in result.output
