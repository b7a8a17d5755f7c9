"""``lookahead generalize`` end to end on the fake point plugins, at tiny scale."""

from __future__ import annotations

import csv
import json

import pytest
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.sweeps import sources
from tests.fakes.point import write_artifacts

PLAN_EVAL_FIELDS = ("method", "object", "actuation", "average_reward", "consecutive_successes",
                    "episode_length", "timesteps_per_success", "runtime_per_success_s",
                    "seconds_per_step")
TINY = ["--episodes", "3", "--num-envs", "2", "--trajectories", "32", "--horizon", "2",
        "--elites", "2"]


GEN = ("generalize", "--sim", "point")


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


def json_report(result) -> dict:
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1])


def one_line_error(result, code: int = 2) -> str:
    assert result.exit_code == code, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    return lines[0]


@pytest.fixture
def artifacts(tmp_path, fake_plugins, monkeypatch):
    root = tmp_path / "pretrained"
    for obj in ("cube", "egg", "parallelepiped"):
        write_artifacts(root, obj)
    monkeypatch.setattr(sources, "PRETRAINED", root)
    return root


def test_density_sweep_resumes_with_identical_results(tmp_path, artifacts):
    prun, drun = artifacts / "cube-full" / "policy", artifacts / "cube-full" / "dynamics"
    out = tmp_path / "gen"
    args = ["generalize", "--policy-run", str(prun), "--dynamics-run", str(drun),
            "--density", "0.5..2", *TINY, "--workers", "0", "--run-dir", str(out), "--json"]
    first = json_report(invoke(*args))
    rows = first["rows"]
    assert [(r["density"], r["method"]) for r in rows] == [
        (d, m) for d in (0.5, 1.0, 2.0) for m in ("ppo", "ppo-mpc")]
    for row in rows:
        for key in PLAN_EVAL_FIELDS:
            assert key in row, key
        assert row["object"] == "cube" and row["actuation"] == "full"
        assert row["episodes"] == 3 and row["policy_object"] == "cube"
        lo, hi = row["average_reward"]["ci95"]
        assert lo <= row["average_reward"]["mean"] <= hi
        assert 1 <= row["episode_length"] <= 12
    # the physics really changed with density: PPO's reward differs between values
    ppo = [r["average_reward"]["mean"] for r in rows if r["method"] == "ppo"]
    assert len(set(ppo)) == 3
    # the exact model at nominal density: planning reaches more goals than the weak
    # policy there (each goal reached draws a new, far one, so the average reward of 3
    # episodes is no measure of it)
    nominal = {r["method"]: r for r in rows if r["density"] == 1.0}
    assert nominal["ppo-mpc"]["consecutive_successes"] > nominal["ppo"]["consecutive_successes"]
    assert first["cells"]["ran"] == 3 and first["cells"]["skipped"] == 0
    assert [g["density"] for g in first["gains"]] == [0.5, 1.0, 2.0]
    assert len(list((out / "cells").glob("*.json"))) == 3
    for name in ("report.md", "report.json", "results.csv", "table.csv", "generalize.png",
                 "config.yaml", "manifest.json"):
        assert (out / name).is_file(), name
    assert (out / "generalize.png").read_bytes()[:4] == b"\x89PNG"
    md = (out / "report.md").read_text()
    assert "| Density multiplier | Average Reward PPO-MPC | Average Reward PPO |" in md
    assert "| 0.5 |" in md and "| 2 |" in md
    with open(out / "table.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [t["density"] for t in table] == ["0.5", "1.0", "2.0"]
    assert float(table[1]["average_reward_mean_ppo"]) == pytest.approx(
        nominal["ppo"]["average_reward"]["mean"])
    with open(out / "results.csv") as fh:
        long = list(csv.DictReader(fh))
    assert len(long) == 6 and list(long[0])[:2] == ["density", "method"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "finished" and manifest["sweep"]["ran"] == 3
    assert any(k.startswith("policy-run:") for k in manifest["inputs"])

    again = invoke(*args)
    second = json_report(again)
    assert second["cells"]["skipped"] == 3 and second["cells"]["ran"] == 0
    assert "skipped 3 of 3 cells" in again.stderr
    assert second["rows"] == rows


def test_failed_cell_is_reported_retried_and_resumed(tmp_path, artifacts):
    flag = tmp_path / "crash-now"
    flag.write_text("")
    out = tmp_path / "gen"
    args = ["generalize", "--sim", "point", "--object", "egg", "--density", "1,2,4",
            *TINY, "--workers", "0",
            "--retries", "1", "--set", "sim.options.crash_density=2",
            "--set", f"sim.options.crash_file={flag}", "--run-dir", str(out)]
    failed = invoke(*args, "--json")
    assert failed.exit_code == 1, failed.output
    report = json.loads(failed.stdout.strip().splitlines()[-1])
    assert report["cells"]["ran"] == 2 and len(report["cells"]["failed"]) == 1
    fail = report["cells"]["failed"][0]
    assert fail["params"] == {"density": 2.0} and fail["attempts"] == 2
    assert fail["error"] == "RuntimeError: simulated crash at density 2"
    assert "failed (attempt 1/2): RuntimeError: simulated crash at density 2; retrying" \
        in failed.stderr
    assert "failed after 2 attempt(s)" in failed.stderr
    assert f"--run-dir {out}" in failed.stderr
    assert {r["density"] for r in report["rows"]} == {1.0, 4.0}
    assert "failed: RuntimeError: simulated crash at density 2" in (out / "report.md").read_text()
    assert json.loads((out / "manifest.json").read_text())["status"] == "failed"

    flag.unlink()
    resumed = json_report(invoke(*args, "--json"))
    assert resumed["cells"]["skipped"] == 2 and resumed["cells"]["ran"] == 1
    assert [r["density"] for r in resumed["rows"]] == [1.0, 1.0, 2.0, 2.0, 4.0, 4.0]
    kept = [r for r in resumed["rows"] if r["density"] != 2.0]
    assert kept == report["rows"]


def test_cross_object_guiding_with_shipped_artifacts(tmp_path, artifacts):
    report = json_report(invoke(
        "generalize", "--sim", "point", "--policy-object", "cube", "--object",
        "egg,parallelepiped", *TINY,
        "--workers", "0", "--run-dir", str(tmp_path / "x"), "--json"))
    assert report["sweep"] == "object"
    assert [(r["object"], r["method"]) for r in report["rows"]] == [
        ("egg", "ppo"), ("egg", "ppo-mpc"), ("parallelepiped", "ppo"),
        ("parallelepiped", "ppo-mpc")]
    assert {r["policy_object"] for r in report["rows"]} == {"cube"}
    runs = report["settings"]
    assert runs["policy_runs"] == [str((artifacts / "cube-full" / "policy").resolve())]
    assert runs["dynamics_runs"] == sorted(
        str((artifacts / f"{o}-full" / "dynamics").resolve()) for o in ("egg", "parallelepiped"))
    md = (tmp_path / "x" / "report.md").read_text()
    assert "| Object |" in md and "| egg |" in md and "policy trained on cube" in md


def test_generalize_matches_plan_eval_on_the_same_cell(tmp_path, artifacts):
    prun, drun = artifacts / "cube-full" / "policy", artifacts / "cube-full" / "dynamics"
    gen = json_report(invoke(
        "generalize", "--policy-run", str(prun), "--dynamics-run", str(drun),
        "--density", "2", *TINY, "--workers", "0", "--run-dir", str(tmp_path / "g"), "--json"))
    pe = json_report(invoke(
        "plan-eval", "--policy-run", str(prun), "--dynamics-run", str(drun), *TINY,
        "--set", "sim.options.density=2", "--set", "timing_steps=0",
        "--run-dir", str(tmp_path / "p"), "--json"))
    for g, p in zip(gen["rows"], pe["rows"]):
        assert g["method"] == p["method"]
        assert set(p) <= set(g)
        for key in ("average_reward", "consecutive_successes", "episode_length"):
            assert g[key] == p[key], key


SIZE_SWEEP = ["generalize", "--sim", "point", "--object", "egg", "--size", "0.8..1.2:3",
              *TINY, "--json"]


def assert_same_rows(expected: dict, got: dict) -> None:
    assert len(got["rows"]) == len(expected["rows"]) == 6
    for a, b in zip(expected["rows"], got["rows"]):
        assert a["method"] == b["method"] and a["size"] == b["size"]
        assert a["average_reward"]["mean"] == pytest.approx(b["average_reward"]["mean"],
                                                            abs=1e-9)
        assert a["episode_length"] == b["episode_length"]


def test_pool_gives_the_inline_results(tmp_path, artifacts):
    inline = json_report(invoke(*SIZE_SWEEP, "--workers", "0", "--run-dir", str(tmp_path / "i")))
    assert [r["size"] for r in inline["rows"]] == [0.8, 0.8, 1.0, 1.0, 1.2, 1.2]
    pool = json_report(invoke(*SIZE_SWEEP, "--workers", "2", "--run-dir", str(tmp_path / "p")))
    assert_same_rows(inline, pool)
    manifest = json.loads((tmp_path / "p" / "manifest.json").read_text())
    assert manifest["sweep"]["executor"] == "local" and manifest["sweep"]["workers"] == 2


def test_ray_gives_the_inline_results(tmp_path, artifacts, ray_local):
    inline = json_report(invoke(*SIZE_SWEEP, "--workers", "0", "--run-dir", str(tmp_path / "i")))
    ray = json_report(invoke(*SIZE_SWEEP, "--executor", "ray", "--run-dir", str(tmp_path / "r")))
    assert_same_rows(inline, ray)
    assert json.loads((tmp_path / "r" / "manifest.json").read_text())["sweep"]["executor"] \
        == "ray"
    again = json_report(invoke(*SIZE_SWEEP, "--executor", "ray", "--run-dir",
                               str(tmp_path / "r")))
    assert again["cells"]["skipped"] == 3 and again["rows"] == ray["rows"]


def test_one_line_errors(tmp_path, artifacts, monkeypatch):
    line = one_line_error(invoke(*GEN, "--object", "cube", "--density", "0.5.."))
    assert "--density '0.5..': a range needs START..STOP" in line
    assert "START..STOP:COUNT" in line and "A,B,C" in line
    line = one_line_error(invoke(*GEN, "--object", "cube"))
    assert "nothing to sweep" in line
    line = one_line_error(invoke(*GEN, "--object", "cube", "--density", "1,2",
                                 "--size", "1,2"))
    assert "one sweep at a time" in line
    line = one_line_error(invoke(*GEN, "--object", "cube,egg", "--density", "1,2"))
    assert "--density sweeps one object" in line
    line = one_line_error(invoke(*GEN, "--policy-object", "cube", "--object", "ball"))
    assert "no shipped policy artifacts" not in line and "ball-full" in line
    line = one_line_error(invoke(*GEN, "--object", "cube", "--actuation", "under",
                                 "--density", "1,2"))
    assert "no shipped policy artifacts for cube (under)" in line and "--policy-run" in line
    prun = artifacts / "cube-full" / "policy"
    line = one_line_error(invoke(*GEN, "--policy-run", str(prun), "--object",
                                 "egg,parallelepiped", "--dynamics-run",
                                 str(artifacts / "egg-full" / "dynamics")))
    assert "--dynamics-run names one model" in line
    monkeypatch.setitem(__import__("sys").modules, "ray", None)
    line = one_line_error(invoke(*GEN, "--object", "cube", "--density", "1",
                                 "--executor", "ray", "--run-dir", str(tmp_path / "r")))
    assert "pip install lookahead[ray]" in line


def test_grids_and_sweep_options_from_a_config_file(tmp_path, artifacts):
    config = tmp_path / "sweep.yaml"
    config.write_text("object: [egg]\ndensity: 1..2\nepisodes: 2\nnum_envs: 1\n"
                      "planner: {options: {trajectories: 16}}\n"
                      "sweep: {workers: 0, retries: 0}\n")
    out = tmp_path / "cfg"
    report = json_report(invoke(*GEN, "--config", str(config), "--run-dir", str(out),
                                "--json"))
    assert [(r["density"], r["object"]) for r in report["rows"]] == [
        (1.0, "egg"), (1.0, "egg"), (2.0, "egg"), (2.0, "egg")]
    assert report["settings"]["planner"]["options"]["trajectories"] == 16
    saved = (out / "config.yaml").read_text()
    assert "density:\n- 1.0\n- 2.0\n" in saved and "retries: 0" in saved
    line = one_line_error(invoke(*GEN, "--config", str(config), "--set", "density=0..2"))
    assert "density '0..2': a geometric range needs START > 0" in line
    line = one_line_error(invoke(*GEN, "--config", str(config), "--set", "density=[1, -2]"))
    assert "density" in line and "greater than 0" in line
