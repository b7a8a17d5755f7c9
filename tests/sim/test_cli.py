"""The CLI end to end at tiny scale: plugin options and ``benchmark sim``."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from lookahead_cli.cli import app

runner = CliRunner()


def _json(result) -> dict:
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_plugins_pybullet_shows_every_option() -> None:
    report = _json(runner.invoke(app, ["plugins", "pybullet", "--json"]))
    rows = {r["option"]: r for r in report["options"]}
    for name in ("object", "actuation", "density", "size", "num_workers", "timestep",
                 "substeps", "solver_iterations", "position_gain", "velocity_gain",
                 "tendon_stiffness", "joint_stiffness", "task.dist_scale",
                 "task.fall_distance", "task.goal_mode", "task.max_episode_steps"):
        assert name in rows, name
        assert rows[name]["description"], name
    assert all(r["description"] for r in rows.values())
    assert rows["substeps"]["default"] == 4 and rows["task.reach_goal_bonus"]["default"] == 250
    assert "RH8DR" in report["summary"]


def test_benchmark_sim_prints_its_figures() -> None:
    result = runner.invoke(app, ["benchmark", "sim", "--json", "--envs", "2", "--steps", "4",
                                 "--repeats", "1", "--set", "warmup=1"])
    report = _json(result)
    for key in ("raw_steps_per_s", "env_steps_per_s_1_worker", "env_steps_per_s_2_workers",
                "raw_cpu_steps_per_s", "env_cpu_steps_per_s_1_worker"):
        assert report[key] > 0, key
    assert "env_cpu_steps_per_s_2_workers" in report
    assert report["ratio_1_worker_to_raw"] == \
        report["env_steps_per_s_1_worker"] / report["raw_steps_per_s"]
    assert report["describe"]["object"] == "cube"


def test_benchmark_sim_rejects_a_bad_option_in_one_line() -> None:
    result = runner.invoke(app, ["benchmark", "sim", "--set", "sim.options.density=-2"])
    assert result.exit_code == 2
    assert "density" in result.output and "Traceback" not in result.output


def test_demo_writes_a_gif_and_a_png(tmp_path) -> None:
    from lookahead_pybullet import demo
    from PIL import Image

    gif, png = tmp_path / "episode.gif", tmp_path / "still.png"
    assert demo.main(["--gif", str(gif), "--png", str(png), "--steps", "6", "--every", "2",
                      "--png-step", "3", "--width", "64", "--height", "48"]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == 4 and im.size == (64, 48)
    with Image.open(png) as im:
        assert im.size == (128, 96)
