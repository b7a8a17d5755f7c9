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
