"""plan-eval on artifacts made by the real commands: train-policy and fit-dynamics on the
PyBullet RH8DR hand at tiny scale (6-step episodes), then plan-eval with a video."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from lookahead_cli.cli import app

SHORT = "sim.options.task.max_episode_steps=6"


def run_json(*args: str) -> dict:
    result = CliRunner().invoke(app, list(args))
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_plan_eval_on_the_hand(tmp_path):
    run_json("train-policy", "--object", "cube", "--steps", "32", "--num-envs", "2",
             "--set", SHORT, "--set", "policy.options.horizon_length=8",
             "--set", "policy.options.trunk_units=[32]", "--run-dir", str(tmp_path / "ppo"),
             "--json")
    run_json("fit-dynamics", "--dataset", str(tmp_path / "ppo" / "transitions.h5"),
             "--epochs", "1", "--set", "dynamics.options.hidden_size=16",
             "--run-dir", str(tmp_path / "dyn"), "--json")
    out = tmp_path / "eval"
    report = run_json("plan-eval", "--policy-run", str(tmp_path / "ppo"),
                      "--dynamics-run", str(tmp_path / "dyn"), "--object", "cube",
                      "--horizon", "2", "--trajectories", "16", "--elites", "2",
                      "--episodes", "2", "--num-envs", "1", "--video",
                      "--set", "timing_steps=2", "--set", "video_width=32",
                      "--set", "video_height=24", "--set", "video_stride=3",
                      "--run-dir", str(out), "--json")
    assert [r["method"] for r in report["rows"]] == ["ppo", "ppo-mpc"]
    for row in report["rows"]:
        assert row["object"] == "cube" and row["actuation"] == "full"
        assert row["episodes"] == 2 and 1 <= row["episode_length"] <= 6
        lo, hi = row["average_reward"]["ci95"]
        assert lo <= row["average_reward"]["mean"] <= hi
        assert row["seconds_per_step"] > 0
    assert report["settings"]["max_episode_steps"] == 6
    gif = (out / "episode.gif").read_bytes()
    assert gif[:3] == b"GIF"
    for name in ("report.md", "results.csv", "episodes.csv", "plan_eval.png"):
        assert (out / name).is_file()
