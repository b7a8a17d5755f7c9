"""``lookahead plan-eval`` end to end on the fake point plugins (tiny scale)."""

from __future__ import annotations

import csv
import json

from typer.testing import CliRunner

from lookahead_cli.cli import app
from tests.fakes.point import write_dynamics_run, write_policy_run


def test_plan_eval_end_to_end_json(tmp_path, fake_plugins):
    prun = write_policy_run(tmp_path / "policy", gain=0.15, std=0.6,
                            sim_options={"object": "cube", "max_episode_steps": 12})
    drun = write_dynamics_run(tmp_path / "dyn")
    out = tmp_path / "eval"
    result = CliRunner().invoke(app, [
        "plan-eval", "--policy-run", str(prun), "--dynamics-run", str(drun),
        "--object", "egg", "--horizon", "2", "--trajectories", "64", "--elites", "2",
        "--episodes", "5", "--num-envs", "2", "--video", "--set", "timing_steps=3",
        "--set", "video_width=32", "--set", "video_height=16", "--run-dir", str(out),
        "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    rows = {r["method"]: r for r in report["rows"]}
    assert set(rows) == {"ppo", "ppo-mpc"}
    for row in rows.values():
        assert row["object"] == "egg" and row["actuation"] == "full"
        assert row["episodes"] == 5
        lo, hi = row["average_reward"]["ci95"]
        assert lo <= row["average_reward"]["mean"] <= hi
        assert 1 <= row["episode_length"] <= 12
        assert row["seconds_per_step"] > 0
        for key in ("consecutive_successes", "timesteps_per_success", "runtime_per_success_s"):
            assert key in row
    # The exact model and a weak policy: planning helps on the same starts.
    assert rows["ppo-mpc"]["average_reward"]["mean"] > rows["ppo"]["average_reward"]["mean"]
    assert report["settings"]["trajectories"] == 64 and report["settings"]["gamma_used"] == 0.99
    for name in ("report.md", "report.json", "results.csv", "episodes.csv", "plan_eval.png",
                 "episode.gif", "config.yaml", "manifest.json"):
        assert (out / name).is_file(), name
    with open(out / "episodes.csv") as fh:
        episodes = list(csv.DictReader(fh))
    assert len(episodes) == 10
    assert [e["seed"] for e in episodes[:5]] == [e["seed"] for e in episodes[5:]]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "finished"
    assert set(manifest["plugins"]) >= {"sim", "planner", "policy", "dynamics"}
    assert any(k.startswith("policy-run:") for k in manifest["inputs"])
    assert "object: egg" in (out / "config.yaml").read_text()
    assert (out / "plan_eval.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "episode.gif").read_bytes()[:3] == b"GIF"


def test_plan_eval_markdown_and_errors(tmp_path, fake_plugins):
    prun = write_policy_run(tmp_path / "policy", sim_options={"max_episode_steps": 6})
    drun = write_dynamics_run(tmp_path / "dyn")
    runner = CliRunner()
    ok = runner.invoke(app, [
        "plan-eval", "--policy-run", str(prun), "--dynamics-run", str(drun),
        "--trajectories", "8", "--episodes", "2", "--num-envs", "1",
        "--set", "timing_steps=0", "--run-dir", str(tmp_path / "md")])
    assert ok.exit_code == 0, ok.output
    md = (tmp_path / "md" / "report.md").read_text()
    assert "| cube ppo-mpc |" in md and "Average Reward" in md
    bad = runner.invoke(app, [
        "plan-eval", "--policy-run", str(prun), "--dynamics-run", str(drun),
        "--trajectories", "4", "--elites", "5", "--run-dir", str(tmp_path / "bad")])
    assert bad.exit_code == 2
    assert "elites (E=5) must be at most trajectories (N=4)" in bad.output
    assert len(bad.output.strip().splitlines()) == 1
    missing = runner.invoke(app, ["plan-eval", "--dynamics-run", str(drun)])
    assert missing.exit_code == 2 and "--policy-run is required" in missing.output
