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
