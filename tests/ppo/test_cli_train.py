"""``lookahead train-policy`` and ``lookahead benchmark train`` end to end, tiny scale."""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pytest
import torch
from lookahead_ppo.plugin import PPOPlugin
from typer.testing import CliRunner

from lookahead_cli.artifacts import load_policy_run
from lookahead_cli.cli import app

runner = CliRunner()

GYM = ["--sim", "gym", "--set", "policy.options.trunk_units=[16,16]",
       "--set", "policy.options.horizon_length=16", "--set", "policy.options.save_every=2",
       "--set", "policy.options.save_last_every=1", "--num-envs", "2",
       "--set", "sim.options.max_episode_steps=50", "--set", "policy.options.save_best_after=0"]


def _train(run_dir, *extra):
    return runner.invoke(app, ["train-policy", *GYM, "--run-dir", str(run_dir), "--json",
                               "--set", "keep_transitions=false", *extra])


def test_train_policy_on_gym_writes_the_run_layout(tmp_path):
    run = tmp_path / "run"
    result = _train(run, "--steps", "256")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["status"] == "finished" and report["steps"] == 256
    assert report["episode_reward"] is not None  # 2 envs x 128 steps: 2 episodes each
    for name in ("config.yaml", "manifest.json", "metrics.jsonl", "report.json", "report.md",
                 "learning_curve.png", "policy/model.safetensors", "policy/policy.json",
                 "checkpoints/last/trainer.json", "checkpoints/best/policy.json"):
        assert (run / name).exists(), name
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [32 * i for i in range(1, 9)]
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "finished"
    # later commands load the final policy through the artifacts module
    loaded = load_policy_run(run, torch.device("cpu"))
    assert loaded.sim.name == "gym" and loaded.policy.obs_size == 3
    direct = PPOPlugin().load(run / "policy", torch.device("cpu"))
    obs = torch.randn(5, 3)
    torch.testing.assert_close(direct.act(obs, True), loaded.policy.act(obs, True))


def test_resume_continues_the_step_counter_and_metrics(tmp_path):
    run = tmp_path / "run"
    assert _train(run, "--steps", "64").exit_code == 0
    result = runner.invoke(app, ["train-policy", "--resume", str(run), "--steps", "128",
                                 "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["start_step"] == 64 and report["steps"] == 128
    steps = [json.loads(x)["step"] for x in (run / "metrics.jsonl").read_text().splitlines()]
    assert steps == [32, 64, 96, 128]
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["resumed_at_step"] == 64
    assert manifest["resumed_from"].endswith("checkpoints/last")


def test_resume_refuses_a_changed_config_in_one_line(tmp_path):
    run = tmp_path / "run"
    assert _train(run, "--steps", "32").exit_code == 0
    result = runner.invoke(app, ["train-policy", "--resume", str(run), "--num-envs", "4"])
    assert result.exit_code == 2
    assert "'num_envs' differs" in result.stderr
    assert len([ln for ln in result.stderr.splitlines() if ln.strip()]) == 1


def test_resume_of_a_run_without_checkpoints_is_a_user_error(tmp_path):
    (tmp_path / "config.yaml").write_text("sim: {name: gym}\npolicy: {name: ppo}\n")
    result = runner.invoke(app, ["train-policy", "--resume", str(tmp_path)])
    assert result.exit_code == 2 and "no checkpoint" in result.stderr


def test_train_policy_feeds_the_transition_writer(tmp_path, monkeypatch):
    calls = {}

    class FakeWriter:
        def __init__(self, path, layout, action_size, goal_size, num_envs, attrs):
            calls.update(path=path, layout=layout, sizes=(action_size, goal_size, num_envs),
                         attrs=attrs, rows=[])

        def add(self, *batch):
            calls["rows"].append([np.array(x) for x in batch])

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            calls["closed"] = exc[0] is None

    fake = types.ModuleType("lookahead_cli.data.writer")
    fake.TransitionWriter = FakeWriter
    monkeypatch.setitem(sys.modules, "lookahead_cli.data.writer", fake)
    import lookahead_cli.data as data_pkg
    monkeypatch.setattr(data_pkg, "writer", fake, raising=False)
    run = tmp_path / "run"
    result = runner.invoke(app, ["train-policy", *GYM, "--run-dir", str(run), "--steps", "256",
                                 "--set", "keep_transitions=true", "--json"])
    assert result.exit_code == 0, result.output
    assert calls["path"] == run / "transitions.h5" and calls["closed"]
    assert calls["sizes"] == (1, 0, 2) and calls["attrs"]["simulator"] == "gym"
    rows = calls["rows"]
    assert len(rows) == 128
    ends = 0
    for (s0, a0, ns0, g0, _r0, te0, tr0), (s1, *_rest) in zip(rows, rows[1:]):
        assert s0.shape == (2, 3) and a0.shape == (2, 1) and g0.shape == (2, 0)
        assert np.abs(a0).max() <= 1.0 and not te0.any()
        for i in range(2):
            if tr0[i]:  # next_state is the pre-reset final state, not the new episode's
                ends += 1
                assert not np.allclose(ns0[i], s1[i])
            else:
                np.testing.assert_array_equal(ns0[i], s1[i])
    assert ends == 4  # 2 envs x (50, 100) within 128 steps


def test_train_policy_keeps_transitions_in_a_readable_dataset(tmp_path):
    from lookahead_cli.data.reader import TransitionDataset

    run = tmp_path / "run"
    result = runner.invoke(app, ["train-policy", *GYM, "--run-dir", str(run), "--steps", "128",
                                 "--set", "keep_transitions=true", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["transitions"] == str(run / "transitions.h5")
    with TransitionDataset(run / "transitions.h5") as ds:
        assert ds.complete
        assert ds.attrs["simulator"] == "gym" and ds.attrs["num_transitions"] == 128
        ep = ds.episode(0)
        assert ep["state"].shape == (50, 3) and ep["truncated"][-1]
    # a resumed session writes its own shard beside the first one
    result = runner.invoke(app, ["train-policy", "--resume", str(run), "--steps", "192",
                                 "--json"])
    assert result.exit_code == 0, result.output
    assert (run / "transitions-000000000128.h5").is_file()


def test_benchmark_train_prints_both_rates_and_their_ratio(tmp_path):
    result = runner.invoke(app, ["benchmark", "train", *GYM, "--steps", "128", "--json",
                                 "--set", "sim_steps=200"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["samples_per_s"] > 0 and report["sim_samples_per_s"] > 0
    assert report["ratio"] == pytest.approx(report["samples_per_s"] /
                                            report["sim_samples_per_s"])
    assert report["steps"] == 128 and report["sim"] == "gym"
    assert 0 < report["first_iteration_s"] <= report["wall_s"]


def test_benchmark_train_rate_leaves_out_the_first_iteration(monkeypatch):
    from lookahead_cli.commands import bench_train

    clock = [0.0]
    monkeypatch.setattr(bench_train.time, "perf_counter", lambda: clock[0])

    class Twin:  # each random-action step takes 10 ms of the fake clock
        num_envs = 2
        task = types.SimpleNamespace(action_size=3)

        def reset(self, seed=None):
            pass

        def step(self, action):
            clock[0] += 0.01

    inter = bench_train._Interleaved(Twin(), lambda step, metrics: None, 0, start=0.0)
    for seconds, step in ((5.0, 100), (2.0, 200), (2.0, 300)):  # 5 s: startup + iteration
        clock[0] += seconds
        inter(step, {})
    assert inter.first_iteration_s == pytest.approx(5.0)
    assert inter.rate(300, clock[0]) == pytest.approx(200 / 4.0)  # not 300 / 9
    assert inter.sim_steps / inter.sim_seconds == pytest.approx(2 / 0.01)


def test_sigterm_saves_a_checkpoint_and_exits_cleanly(tmp_path):
    import os
    import signal
    import subprocess
    import time

    run = tmp_path / "run"
    cmd = [sys.executable, "-c", "from lookahead_cli.cli import run; run()", "train-policy",
           *GYM, "--run-dir", str(run), "--steps", "10000000", "--json",
           "--set", "keep_transitions=false", "--set", "print_every_s=0.5"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    metrics = run / "metrics.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (metrics.exists() and
                                               len(metrics.read_text().splitlines()) >= 2):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    report = json.loads(out)
    assert report["status"] == "stopped" and "Traceback" not in err
    assert "--resume" in err
    meta = json.loads((run / "checkpoints/last/trainer.json").read_text())
    assert meta["step"] == report["steps"] > 0
    assert json.loads((run / "manifest.json").read_text())["status"] == "stopped"


@pytest.mark.parametrize("actuation,state_size", [("full", 61), ("under", 50)])
def test_train_policy_on_the_pybullet_hand_tiny(tmp_path, actuation, state_size):
    from lookahead_cli.data.reader import TransitionDataset

    run = tmp_path / "run"
    result = runner.invoke(app, [
        "train-policy", "--object", "cube", "--actuation", actuation, "--num-envs", "2",
        "--steps", "256", "--run-dir", str(run), "--json",
        "--set", "policy.options.horizon_length=32", "--set", "policy.options.trunk_units=[32]",
        "--set", "sim.options.num_workers=1"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["status"] == "finished" and report["steps"] == 256
    policy = PPOPlugin().load(run / "policy", torch.device("cpu"))
    assert policy.action_size == (17 if actuation == "full" else 6)
    with TransitionDataset(run / "transitions.h5") as ds:
        assert ds.layout.size == state_size and ds.attrs["actuation"] == actuation
        assert ds.attrs["num_transitions"] == 256


def test_resume_may_change_the_curriculums_pace_but_not_its_goals():
    from lookahead_cli.errors import UserError
    from lookahead_cli.stages.train import TrainPolicyConfig, _check_unchanged

    saved = TrainPolicyConfig.model_validate(
        {"curriculum": {"enabled": True, "promote_at": 0.6}}).model_dump(mode="json")
    paced = TrainPolicyConfig.model_validate(
        {"curriculum": {"enabled": True, "promote_at": 0.45, "demote_at": 0.25},
         "steps": 10})
    _check_unchanged(saved, paced)  # the bars and the budget may change
    for changed, key in (({"enabled": True, "stages": ["yaw"]}, "curriculum.stages"),
                         ({"enabled": False}, "curriculum.enabled")):
        with pytest.raises(UserError, match=f"'{key}' differs"):
            _check_unchanged(saved, TrainPolicyConfig.model_validate({"curriculum": changed}))
