"""``lookahead check`` on real test-only distributions, each with one planted fault."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lookahead_cli.cli import app

runner = CliRunner()


def check(*args: str):
    return runner.invoke(app, ["check", *args])


def error_lines(result) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.startswith("error:")]


def test_an_honest_simulator_passes_every_check_and_prints_a_table(faulty):
    result = check("sim", "honest", "--num-envs", "4")
    assert result.exit_code == 0, result.output
    assert f"{faulty('honest')}: every check passed" in result.stdout
    for name in ("reward", "final_state", "determinism", "episode_stats", "truncated"):
        assert name in result.stdout
    report = json.loads(check("sim", "honest", "--json").stdout)
    statuses = {c["name"]: c["status"] for c in report["checks"]}
    assert report["ok"] and set(statuses.values()) <= {"pass", "skip"}
    # the rollout went through successes, terminations and time-outs
    cov = report["coverage"]
    assert cov["successes"] > 0 and cov["terminated"] > 0 and cov["truncated"] > 0


@pytest.mark.parametrize("name, check_name, words", [
    ("dishonest", "reward", "but task.reward(state, action, final_state, goal) ="),
    ("nondeterministic", "determinism", "two fresh environments reset with seed 0 gave "
                                     "different state at reset()"),
    ("wrong-final", "final_state", "equals the state after the reset"),
    ("raising", "step", "raised RuntimeError: actuator 3 exploded"),
    ("badquat", "reserved_names", "object_quat[3], but object_quat is a reserved name of "
                                  "size 4"),
])
def test_each_planted_fault_is_one_line_naming_the_check_and_the_plugin(
        faulty, name, check_name, words):
    result = check("sim", name)
    assert result.exit_code == 2, result.output
    lines = error_lines(result)
    assert lines, result.output
    first = f"error: check {check_name} failed for {faulty(name)}: "
    assert any(line.startswith(first) and words in line for line in lines), lines
    assert "every check passed" not in result.stdout


def test_the_dishonest_reward_fails_only_the_reward_check(faulty):
    report = json.loads(check("sim", "dishonest", "--json").stdout)
    failed = [c["name"] for c in report["checks"] if c["status"] == "fail"]
    assert failed == ["reward"]


def test_wrong_final_state_is_caught_also_by_the_task_checks(faulty):
    report = json.loads(check("sim", "wrong-final", "--json").stdout)
    failed = {c["name"] for c in report["checks"] if c["status"] == "fail"}
    # the reset state is not where the reward or the fall was decided
    assert {"final_state", "reward"} <= failed


def test_options_reach_the_plugin_and_a_typo_lists_the_valid_fields(faulty):
    ok = check("sim", "raising", "--set", "sim.options.fail_after=1000", "--json")
    assert ok.exit_code == 0, ok.output
    bad = check("sim", "honest", "--set", "sim.options.arenna=2")
    assert bad.exit_code == 2
    assert error_lines(bad) == [
        "error: sim.options.arenna: unknown field (sim.options has: max_episode_steps, "
        "arena, fail_after, success_radius)"]


def test_debug_prints_the_plugin_traceback(faulty):
    result = check("sim", "raising", "--debug")
    assert result.exit_code == 2
    assert "Traceback" in result.stderr and "in step" in result.stderr


def test_check_dynamics_on_a_simulator_layout(faulty):
    result = check("dynamics", "exact", "--sim", "honest")
    assert result.exit_code == 0, result.output
    assert f"{faulty('exact', 'dynamics')}: every check passed" in result.stdout
    # the built-in models keep the contract on a third party's layout too
    mlp = check("dynamics", "mlp", "--sim", "honest", "--json")
    assert mlp.exit_code == 0, mlp.output
    assert json.loads(mlp.stdout)["ok"]


def test_check_policy_and_planner(faulty):
    result = check("policy", "steady", "--sim", "honest", "--steps", "8")
    assert result.exit_code == 0, result.output
    assert f"{faulty('steady', 'policy')}: every check passed" in result.stdout
    result = check("planner", "lookahead", "--sim", "honest", "--set",
                   "planner.options.trajectories=16")
    assert result.exit_code == 0, result.output
    wild = check("policy", "wild", "--sim", "honest", "--steps", "8")
    assert wild.exit_code == 2
    lines = error_lines(wild)
    label = faulty("wild", "policy")
    assert any(line.startswith(f"error: check act failed for {label}: act() returned "
                               "actions outside [-1, 1]") for line in lines), lines
    assert any(line.startswith(f"error: check deterministic failed for {label}")
               for line in lines), lines
