"""``lookahead benchmark planner`` at tiny scale (figures printed, never asserted)."""

from __future__ import annotations

import json

import torch
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.planning import bench


def test_benchmark_planner_json_rows():
    result = CliRunner().invoke(app, [
        "benchmark", "planner", "--trajectories", "8", "--trajectories", "16",
        "--horizon", "1", "--horizon", "3", "--autocast", "both",
        "--set", "min_time_s=0.01", "--set", "standin_policy_units=[16]",
        "--set", "standin_dynamics_units=[16]", "--set", "dynamics.name=no-such-model",
        "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    rows = report["rows"]
    assert [(r["trajectories"], r["horizon"], r["autocast"]) for r in rows] == [
        (n, h, m) for n in (8, 16) for h in (1, 3) for m in ("none", "bf16")]
    for r in rows:
        assert r["ms_per_decision"] > 0 and r["roofline_ms"] > 0
        assert r["ratio"] == r["ms_per_decision"] / r["roofline_ms"]
        assert r["gflop_per_decision"] > 0
    assert "action_max_abs_diff_vs_fp32" in rows[1] and "same_elites_as_fp32" in rows[1]
    assert report["networks"]["dynamics"].startswith("stand-in")
    assert report["threads"] == 1


def test_recorded_matmul_work_matches_the_network_shapes():
    # One linear layer of 3 -> 5 on 7 rows: 2 * 7 * 3 * 5 FLOP, replayable.
    layer = torch.nn.Linear(3, 5)
    x = torch.randn(7, 3)
    for mode in (torch.inference_mode, torch.no_grad):
        with mode():
            calls = bench.record_matmuls(lambda: layer(x))
        assert sum(c.flops for c in calls) == 2 * 7 * 3 * 5
        bench.replay(calls, torch.device("cpu"))()
    with torch.inference_mode():
        calls = bench.record_matmuls(lambda: torch.bmm(torch.randn(2, 4, 3),
                                                       torch.randn(2, 3, 6)))
    assert [c.op for c in calls] == ["bmm"] and calls[0].flops == 2 * 2 * 4 * 3 * 6
