"""``lookahead benchmark cost`` end to end on the fake point plugins, and its maths."""

from __future__ import annotations

import csv
import json

import pytest
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.sweeps.tables import pareto_front
from tests.fakes.point import write_artifacts


def test_pareto_front():
    points = [(1.0, 0.5), (2.0, 0.4), (2.0, 0.9), (3.0, 0.9), (0.5, -0.1), (4.0, 2.0),
              (1.0, 0.5)]
    assert pareto_front(points) == [True, False, True, False, True, True, True]
    assert pareto_front([(1.0, None), (2.0, 1.0)]) == [False, True]
    assert pareto_front([(float("nan"), 1.0)]) == [False]
    assert pareto_front([]) == []


def brute_front(rows):
    """The front by definition, for checking the report."""
    mpc = [r for r in rows if r["method"] == "ppo-mpc"]
    out = {}
    for r in mpc:
        c, g = r["seconds_per_step"], r["reward_gain"]["mean"]
        out[(r["horizon"], r["trajectories"], r["elites"])] = not any(
            o is not r and o["seconds_per_step"] <= c and o["reward_gain"]["mean"] >= g
            and (o["seconds_per_step"] < c or o["reward_gain"]["mean"] > g) for o in mpc)
    return out


def test_cost_end_to_end(tmp_path, fake_plugins):
    prun, drun = write_artifacts(tmp_path / "art", "cube")
    out = tmp_path / "cost"
    args = ["benchmark", "cost", "--policy-run", str(prun), "--dynamics-run", str(drun),
            "--horizon", "1,2", "--trajectories", "1..4", "--elites", "1,2", "--episodes", "2",
            "--num-envs", "2", "--timing-steps", "3", "--workers", "0", "--run-dir", str(out),
            "--json"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    rows = report["rows"]
    # N in 1, 2, 4 and E in 1, 2: (N=1, E=2) is left out for each H
    assert report["settings"]["left_out"] == [[1, 1, 2], [2, 1, 2]]
    assert [r["method"] for r in rows] == ["ppo"] + ["ppo-mpc"] * 10
    ppo = rows[0]
    assert ppo["horizon"] is None and ppo["reward_gain"] is None and ppo["cost_ratio"] == 1.0
    for row in rows:
        assert row["object"] == "cube" and row["seconds_per_step"] > 0
        assert row["iterations_per_second"] == pytest.approx(1.0 / row["seconds_per_step"])
        assert row["controller_seconds_per_step"] <= row["seconds_per_step"]
        for key in ("timesteps_per_success", "runtime_per_success_s", "average_reward",
                    "consecutive_successes", "episode_length"):
            assert key in row
        if row["timesteps_per_success"] is not None:
            assert row["runtime_per_success_s"] == pytest.approx(
                row["timesteps_per_success"] * row["seconds_per_step"])
    mpc = rows[1:]
    for row in mpc:
        diff = row["reward_gain"]["mean"]
        assert diff == pytest.approx(row["average_reward"]["mean"]
                                     - ppo["average_reward"]["mean"], abs=1e-9)
        assert row["cost_ratio"] == pytest.approx(row["seconds_per_step"]
                                                  / ppo["seconds_per_step"])
    assert {(r["horizon"], r["trajectories"], r["elites"]): r["pareto"] for r in mpc} \
        == brute_front(rows)
    assert any(r["pareto"] for r in mpc)
    assert (out / "cost.png").read_bytes()[:4] == b"\x89PNG"
    md = (out / "report.md").read_text()
    assert "| Object | Method | H | N | E | s / step | it / s |" in md
    assert "Left out (E > N): H1 N1 E2, H2 N1 E2." in md
    with open(out / "results.csv") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 11 and list(table[0])[:5] == ["object", "method", "horizon",
                                                         "trajectories", "elites"]
    assert report["cells"]["cells"] == 11 and report["cells"]["ran"] == 11

    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0, again.output
    second = json.loads(again.stdout.strip().splitlines()[-1])
    assert second["cells"]["skipped"] == 11 and second["rows"] == rows


def test_cost_grid_errors(tmp_path, fake_plugins):
    prun, drun = write_artifacts(tmp_path / "art", "cube")
    runner = CliRunner()
    base = ["benchmark", "cost", "--policy-run", str(prun), "--dynamics-run", str(drun)]
    bad = runner.invoke(app, [*base, "--horizon", "1..2:3"])
    assert bad.exit_code == 2 and "--horizon '1..2:3'" in bad.stderr
    assert "whole numbers" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    none = runner.invoke(app, [*base, "--trajectories", "1", "--elites", "2"])
    assert none.exit_code == 2 and "every (H, N, E) in the grid has E > N" in none.stderr
