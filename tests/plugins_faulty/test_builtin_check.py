"""The built-in hand simulators pass ``lookahead check`` (a short rollout: no episode
ends, so truncated and final_state are skipped here; ``lookahead check sim pybullet``
runs the whole 600-step episode)."""

from __future__ import annotations

import pytest

from lookahead_cli import registry
from lookahead_cli.plugin_check import SimCheckOptions, check_simulator


@pytest.mark.parametrize("name", ["pybullet", "mujoco"])
def test_builtin_hand_simulators_keep_the_contract(name):
    if not any(e.name == name for e in registry.list_plugins("simulator")):
        pytest.skip(f"{name} is not installed")
    factory = registry.load("simulator", name)
    report = check_simulator(factory, factory.Options(),
                             SimCheckOptions(num_envs=2, steps=20, determinism_steps=10))
    assert report.ok, report.lines()
    statuses = {r.name: r.status for r in report.results}
    assert statuses["reward"] == statuses["determinism"] == "pass"
    assert statuses["reserved_names"] == "pass"


def test_the_boundary_overhead_benchmark_prints_its_rows():
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, str(root / "examples" / "benchmarks" /
                                              "boundary_overhead.py"),
                          "--sim", "gym", "--calls", "5", "--rounds", "1"], cwd=root,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = json.loads(out.stdout)["rows"]
    assert set(rows) == {"step", "act", "predict"}
    assert all(r["direct_us"] > 0 and r["wrapped_us"] > 0 for r in rows.values())


def test_check_sim_pybullet_sees_successes_falls_and_time_outs(tmp_path):
    """Under random actions the hand reaches no goal and drops nothing within a check's
    rollout at the task's own settings; loose ones (a goal within 3 rad, a fall at 2 cm,
    20-step episodes) make every kind of episode end happen, so that the reward, success,
    terminated, truncated and final_state checks see each."""
    import json

    from typer.testing import CliRunner

    from lookahead_cli.cli import app

    if not any(e.name == "pybullet" for e in registry.list_plugins("simulator")):
        pytest.skip("pybullet is not installed")
    result = CliRunner().invoke(app, [
        "check", "sim", "pybullet", "--num-envs", "4", "--steps", "50", "--json",
        "--set", "sim.options.task.success_tolerance=3.0",
        "--set", "sim.options.task.fall_distance=0.02",
        "--set", "sim.options.task.max_episode_steps=20"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    cover = report["coverage"]
    assert cover["successes"] > 0 and cover["terminated"] > 0 and cover["truncated"] > 0, \
        cover
    statuses = {c["name"]: c["status"] for c in report["checks"]}
    assert report["ok"] and set(statuses.values()) == {"pass"}, statuses
    for name in ("reward", "success", "terminated", "truncated", "final_state",
                 "goal_changes", "episode_stats", "determinism"):
        assert statuses[name] == "pass", name
