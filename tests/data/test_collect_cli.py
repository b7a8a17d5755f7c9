"""``lookahead collect`` end to end on the fake linear simulator (no pybullet needed)."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.data import TransitionDataset
from lookahead_cli.data.synthetic import TINY_LAYOUT, LinearSystem

runner = CliRunner()


def _json(result):
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_collect_uniform_random_actions(fake_plugins, tmp_path):
    out = tmp_path / "d.h5"
    result = runner.invoke(app, ["collect", "--sim", "fakelin", "--object", "parallelepiped",
                                 "--transitions", "160", "--num-envs", "4", "--out", str(out),
                                 "--run-dir", str(tmp_path / "run"), "--seed", "3", "--json"])
    report = _json(result)
    assert report["transitions"] == 160 and report["policy"] == "uniform-random"
    with TransitionDataset(out) as ds:
        assert ds.num_transitions == 160 and ds.complete
        assert ds.layout == TINY_LAYOUT and ds.goal_size == 4
        assert ds.attrs["policy"] == "uniform-random" and ds.attrs["policy_sha256"] == ""
        assert ds.attrs["simulator"] == "fakelin" and ds.attrs["object"] == "parallelepiped"
        assert ds.attrs["seed"] == 3 and ds.attrs["max_episode_steps"] == 30
        data = ds.read(0, ds.num_transitions, ["state", "action", "next_state", "truncated"])
        # the recorded transitions are the simulator's: next = f(state, action)
        system = LinearSystem.random(TINY_LAYOUT, 2, seed=3)
        np.testing.assert_allclose(system.step(data["state"], data["action"]),
                                   data["next_state"], atol=1e-6)
        assert np.abs(data["action"]).max() <= 1.0
        assert data["truncated"].sum() > 0  # 30-step time limit inside 40 steps
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["status"] == "finished" and manifest["dataset_sha256"]
    # nothing is overwritten without --force
    again = runner.invoke(app, ["collect", "--sim", "fakelin", "--transitions", "8",
                                "--num-envs", "4", "--out", str(out),
                                "--run-dir", str(tmp_path / "run2")])
    assert again.exit_code == 2 and "--force" in again.output


def test_collect_from_a_policy_run_uses_its_simulator(fake_policy_run, tmp_path):
    out = tmp_path / "p.h5"
    report = _json(runner.invoke(app, [
        "collect", "--policy-run", str(fake_policy_run), "--transitions", "60",
        "--num-envs", "3", "--noise", "0.1", "--out", str(out),
        "--run-dir", str(tmp_path / "run"), "--json"]))
    assert report["policy"] == "policy-run"
    with TransitionDataset(out) as ds:
        # simulator and options come from the policy run's config.yaml
        assert ds.attrs["simulator"] == "fakelin" and ds.attrs["object"] == "egg"
        assert ds.attrs["max_episode_steps"] == 25
        assert len(ds.attrs["policy_sha256"]) == 64 and ds.attrs["noise"] == 0.1
        action = ds.read(0, 60, ["action"])["action"]
        assert np.abs(action).max() <= 1.0 and action.std() > 0
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert any(k.startswith("policy:") for k in manifest["inputs"])


def test_collect_with_two_workers_merges_shards(fake_plugins, tmp_path):
    out = tmp_path / "w.h5"
    report = _json(runner.invoke(app, [
        "collect", "--sim", "fakelin", "--transitions", "40", "--num-envs", "2",
        "--workers", "2", "--out", str(out), "--run-dir", str(tmp_path / "run"), "--json"]))
    assert report["transitions"] == 40 and report["workers"] == 2
    with TransitionDataset(out) as ds:
        assert ds.num_transitions == 40
        assert [m["seed"] for m in ds.attrs["merged_from"]] == [0, 1_000_003]
        assert set(ds.file["episodes/shard"][:].tolist()) == {0, 1}
    assert not (tmp_path / "run" / "shards").exists()


def test_collect_merge_mode_and_then_fit(fake_plugins, tmp_path):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    for path, seed in ((a, "1"), (b, "2")):
        _json(runner.invoke(app, ["collect", "--sim", "fakelin", "--transitions", "300",
                                  "--num-envs", "5", "--out", str(path), "--seed", seed,
                                  "--run-dir", str(tmp_path / f"run-{seed}"), "--json"]))
    merged = tmp_path / "ab.h5"
    report = _json(runner.invoke(app, ["collect", "--merge", str(a), "--merge", str(b),
                                       "--out", str(merged), "--run-dir",
                                       str(tmp_path / "merge"), "--json"]))
    assert report["transitions"] == 600
    fit = _json(runner.invoke(app, [
        "fit-dynamics", "--dataset", str(merged), "--dynamics", "mlp", "--epochs", "2",
        "--set", "dynamics.options.hidden_size=32", "--set", "tensorboard=false",
        "--run-dir", str(tmp_path / "fit"), "--json"]))
    assert fit["dataset"]["simulator_check"] == "matches simulator 'fakelin'"
    assert fit["test"]["transitions"] > 0


def test_interrupted_collection_keeps_a_partial_shard(fake_plugins, tmp_path):
    from lookahead_cli.data.collector import ShardJob, run_shard
    from tests.fakes import linear as fake

    final = tmp_path / "stopped.h5"
    job = ShardJob(index=0, sim_target="tests.fakes.linear:FakeLinearSim",
                   sim_name="fakelin", sim_options={}, num_envs=3, seed=0,
                   transitions=300, path=str(final))
    steps = []
    summary = run_shard(job, factory=fake.FakeLinearSim(),
                        progress=lambda n, finished: steps.append(n),
                        should_stop=lambda: len(steps) >= 7)
    assert summary["interrupted"] and summary["transitions"] == 21
    assert not final.exists() and summary["path"] == str(tmp_path / "stopped.partial-1.h5")
    with TransitionDataset(summary["path"]) as ds:
        assert not ds.complete and ds.num_transitions == 21


def test_progress_receives_each_finished_episodes_successes(fake_plugins, tmp_path):
    from lookahead_cli.data.collector import ShardJob, run_shard
    from lookahead_cli.stages.collect import _progress
    from tests.fakes import linear as fake

    job = ShardJob(index=0, sim_target="tests.fakes.linear:FakeLinearSim",
                   sim_name="fakelin", sim_options={}, num_envs=3, seed=0,
                   transitions=300, path=str(tmp_path / "d.h5"))
    calls = []
    summary = run_shard(job, factory=fake.FakeLinearSim(),
                        progress=lambda n, finished: calls.append((n, finished)))
    assert sum(n for n, _ in calls) == summary["transitions"] == 300
    finished = [v for _, f in calls for v in f]
    assert len(finished) == summary["finished_episodes"] > 0
    assert all(v == 0.0 for v in finished)  # the fake sim reaches no goal
    bar = _progress(10)
    bar.advance(4, [])
    fields = bar.progress.tasks[0].fields
    assert (fields["episodes"], fields["goals_per_episode"]) == (0, "-")
    bar.advance(4, [2.0, 1.0, float("nan")])  # NaN: not a finished episode's count
    bar.advance(2, [0.0])
    fields = bar.progress.tasks[0].fields
    assert bar.progress.tasks[0].completed == 10
    assert (fields["episodes"], fields["goals_per_episode"]) == (3, "1.00")


def test_ctrl_c_during_collect_exits_130_and_lists_partial_shards(fake_plugins, tmp_path,
                                                                  monkeypatch):
    from lookahead_cli import runs

    class StopAfter(runs.StopFlag):
        calls = 0

        def __call__(self) -> bool:
            StopAfter.calls += 1
            return StopAfter.calls >= 4

    monkeypatch.setattr(runs, "StopFlag", StopAfter)
    out = tmp_path / "d.h5"
    result = runner.invoke(app, ["collect", "--sim", "fakelin", "--transitions", "400",
                                 "--num-envs", "2", "--out", str(out),
                                 "--run-dir", str(tmp_path / "run"), "--json"])
    assert result.exit_code == 130
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["interrupted"] and report["transitions"] == 8
    assert report["partial_shards"] == [str(tmp_path / "d.partial-1.h5")]
    assert not out.exists()
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"


def test_a_stop_sent_to_collect_alone_reaches_its_workers(fake_plugins, tmp_path, monkeypatch):
    # kill -INT <pid> (or a scheduler's SIGTERM) reaches the parent only, not its process
    # group: the parent must tell the workers, which keep their partial shards.
    from lookahead_cli import runs

    class StopLater(runs.StopFlag):
        calls = 0

        def __call__(self) -> bool:
            StopLater.calls += 1
            return StopLater.calls >= 3

    monkeypatch.setattr(runs, "StopFlag", StopLater)  # the parent's; the workers' are real
    out = tmp_path / "d.h5"
    result = runner.invoke(app, ["collect", "--sim", "fakelin", "--transitions", "4000000",
                                 "--num-envs", "2", "--workers", "2", "--out", str(out),
                                 "--run-dir", str(tmp_path / "run"), "--json"])
    assert result.exit_code == 130, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["interrupted"] and 0 < report["transitions"] < 4000000
    assert len(report["partial_shards"]) == 2 and not out.exists()


def test_fit_refuses_a_dataset_whose_layout_differs_from_its_simulator(fake_plugins, tmp_path):
    from lookahead_cli.data.synthetic import TINY_LINEAR_LAYOUT, write_linear_dataset

    path = write_linear_dataset(tmp_path / "odd.h5", LinearSystem.random(TINY_LINEAR_LAYOUT, 3),
                                steps=40, attrs={"simulator": "fakelin", "sim_options": {}})
    result = runner.invoke(app, ["fit-dynamics", "--dataset", str(path),
                                 "--run-dir", str(tmp_path / "fit")])
    assert result.exit_code == 2
    line = result.output.strip()
    assert "\n" not in line and "odd.h5" in line and "simulator 'fakelin'" in line
    assert TINY_LINEAR_LAYOUT.describe() in line and TINY_LAYOUT.describe() in line


def test_collect_takes_torch_threads_like_the_other_stages(fake_plugins, tmp_path):
    import torch
    import yaml

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        result = runner.invoke(app, ["collect", "--sim", "fakelin", "--transitions", "16",
                                     "--num-envs", "4", "--set", "torch_threads=1",
                                     "--run-dir", str(tmp_path / "run"), "--json"])
        assert _json(result)["transitions"] == 16
        assert torch.get_num_threads() == 1
        resolved = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())
        assert resolved["torch_threads"] == 1
        bad = runner.invoke(app, ["collect", "--sim", "fakelin", "--transitions", "16",
                                  "--set", "torch_threads=0", "--run-dir", str(tmp_path / "r2")])
        assert bad.exit_code == 2 and "torch_threads" in bad.output
        assert len(bad.output.strip().splitlines()) == 1
    finally:
        torch.set_num_threads(before)
