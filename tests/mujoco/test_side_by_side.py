"""examples/benchmarks/sim_side_by_side.py at tiny scale: its report and its options."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "examples" / "benchmarks" / "sim_side_by_side.py"


def _report(capsys, *argv: str) -> dict:
    spec = importlib.util.spec_from_file_location("sim_side_by_side", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_side_by_side_reports_speed_and_fall_counts_of_both_engines(capsys) -> None:
    report = _report(capsys, "--envs", "2", "--steps", "3", "--repeats", "1",
                     "--fall-envs", "2", "--fall-steps", "4")
    assert set(report["cpu_steps_per_s"]) == {"pybullet", "mujoco"}
    assert report["ratio_mujoco_env_to_pybullet_env"] > 0
    for engine in ("pybullet", "mujoco"):
        for kind in ("fresh", "held"):
            falls = report["falls"][engine][kind]
            assert falls["minutes"] == pytest.approx(2 * 4 / 60 / 60)  # 8 steps of 1/60 s
            assert falls["falls"] >= 0
            assert falls["falls_per_min"] == pytest.approx(falls["falls"] / falls["minutes"])


def test_side_by_side_falls_only_runs_one_engine_with_its_options(capsys) -> None:
    report = _report(capsys, "--falls-only", "--backend", "mujoco", "--fall-envs", "1",
                     "--fall-steps", "3", "--set", "wrist_kv=2.5")
    assert "cpu_steps_per_s" not in report
    assert set(report["falls"]) == {"mujoco"}
    assert report["mujoco_options"] == {"wrist_kv": 2.5}
    assert report["fall_envs"] == 1 and report["fall_steps"] == 3
