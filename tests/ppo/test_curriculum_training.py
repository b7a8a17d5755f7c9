"""train-policy with the goal curriculum: logged, checkpointed, continued on --resume."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from lookahead_cli.cli import app

runner = CliRunner()

# a window of 4 goals and a low bar promote within the few episodes of a tiny run
HAND = ["--object", "cube", "--num-envs", "2", "--json",
        "--set", "policy.options.trunk_units=[16]", "--set", "policy.options.horizon_length=16",
        "--set", "policy.options.save_last_every=1", "--set", "keep_transitions=false",
        "--set", "sim.options.task.max_episode_steps=8",
        "--set", "curriculum.enabled=true", "--set", "curriculum.window=2",
        "--set", "curriculum.promote_at=0.01", "--set", "curriculum.start_angle=0.4"]


def _rows(run):
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def _trainer(run):
    return json.loads((run / "checkpoints" / "last" / "trainer.json").read_text())


def test_curriculum_is_logged_checkpointed_and_resumed(tmp_path):
    run = tmp_path / "run"
    result = runner.invoke(app, ["train-policy", *HAND, "--steps", "96", "--run-dir", str(run)])
    assert result.exit_code == 0, result.output
    rows = _rows(run)
    assert all("curriculum_max_angle" in r and "curriculum_stage" in r for r in rows)
    saved = _trainer(run)["curriculum"]
    assert saved["goals_seen"] > 0 and saved["max_angle"] == rows[-1]["curriculum_max_angle"]
    # the config records the curriculum as a training setting, not as the task's
    config = (run / "config.yaml").read_text()
    assert "curriculum:" in config and "enabled: true" in config
    result = runner.invoke(app, ["train-policy", "--resume", str(run), "--steps", "128",
                                 "--json"])
    assert result.exit_code == 0, result.output
    resumed = _trainer(run)["curriculum"]
    # the resumed run counted on from the saved curriculum, not from a fresh one
    assert resumed["goals_seen"] > saved["goals_seen"]
    assert resumed["promotions"] >= saved["promotions"]
    first_new = [r for r in _rows(run) if r["step"] > 96][0]
    assert first_new["curriculum_max_angle"] >= saved["max_angle"]


def test_a_curriculum_on_a_simulator_without_one_is_a_one_line_error(tmp_path):
    result = runner.invoke(app, ["train-policy", "--sim", "gym", "--steps", "32",
                                 "--num-envs", "1", "--set", "curriculum.enabled=true",
                                 "--run-dir", str(tmp_path / "run")])
    assert result.exit_code == 2
    assert "offers no goal curriculum" in result.output
    assert "Traceback" not in result.output


def test_a_curriculum_whose_goals_count_as_reached_at_once_is_refused(tmp_path):
    result = runner.invoke(app, ["train-policy", *HAND, "--steps", "32",
                                 "--set", "curriculum.min_angle=0.05",
                                 "--run-dir", str(tmp_path / "run")])
    assert result.exit_code == 2
    assert "must exceed the task's success_tolerance" in result.output


def test_benchmark_learn_evaluates_each_checkpoint_on_task_and_curriculum_goals(tmp_path):
    run = tmp_path / "run"
    result = runner.invoke(app, ["train-policy", *HAND, "--steps", "96", "--run-dir", str(run),
                                 "--set", "policy.options.save_every=1"])
    assert result.exit_code == 0, result.output
    steps = sorted(int(p.name.removeprefix("step_")) for p in (run / "checkpoints").glob("step_*"))
    assert steps == [32, 64, 96]
    args = ["benchmark", "learn", str(run), "--episodes", "2", "--num-envs", "2", "--json"]
    result = runner.invoke(app, [*args, "--every", "2", "--run-dir", str(tmp_path / "b1")])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    # every 2nd checkpoint counted back from the last
    assert [r["step"] for r in report["rows"]] == [32, 96]
    for row in report["rows"]:
        assert 0 <= row["task"]["goals_per_episode"] and row["task"]["episode_length"] > 0
        assert row["curriculum"]["stage_name"] == "yaw"
    assert (tmp_path / "b1" / "learn.png").exists() and (tmp_path / "b1" / "learn.csv").exists()
    cached = sorted(p.name for p in (run / "learn").glob("*.json"))
    assert len(cached) == 2
    # a second run with a budget reads the cache and evaluates nothing new
    result = runner.invoke(app, [*args, "--budget", "64", "--run-dir", str(tmp_path / "b2")])
    assert result.exit_code == 0, result.output
    assert [r["step"] for r in json.loads(result.stdout)["rows"]] == [32, 64]
    assert len(list((run / "learn").glob("*.json"))) == 3
    again = runner.invoke(app, [*args, "--budget", "64", "--run-dir", str(tmp_path / "b3")])
    assert json.loads(again.stdout)["rows"] == json.loads(result.stdout)["rows"]
    # a corrupt cached result (an interrupted write by an older version) is evaluated again
    broken = sorted((run / "learn").glob("*.json"))[0]
    broken.write_text("{not json")
    healed = runner.invoke(app, [*args, "--budget", "64", "--run-dir", str(tmp_path / "b4")])
    assert healed.exit_code == 0, healed.output
    assert json.loads(healed.stdout)["rows"] == json.loads(result.stdout)["rows"]
    assert json.loads(broken.read_text())["task"]


def test_benchmark_learn_refuses_a_directory_without_checkpoints(tmp_path):
    (tmp_path / "x").mkdir()
    result = runner.invoke(app, ["benchmark", "learn", str(tmp_path / "x")])
    assert result.exit_code == 2
    assert "checkpoints" in result.output and "Traceback" not in result.output


def test_benchmark_learn_names_a_checkpoint_whose_curriculum_is_not_its_runs(tmp_path):
    run = tmp_path / "run"
    result = runner.invoke(app, ["train-policy", *HAND, "--steps", "32", "--run-dir", str(run),
                                 "--set", "policy.options.save_every=1",
                                 "--set", "curriculum.stages=[yaw,any]"])
    assert result.exit_code == 0, result.output
    # a checkpoint in the second stage, copied beside a config with one stage
    ckpt = next((run / "checkpoints").glob("step_*"))
    trainer = json.loads((ckpt / "trainer.json").read_text())
    trainer["curriculum"]["stage_index"] = 1
    (ckpt / "trainer.json").write_text(json.dumps(trainer))
    config = (run / "config.yaml").read_text()
    (run / "config.yaml").write_text(config.replace("  - yaw\n  - any\n", "  - any\n"))
    result = runner.invoke(app, ["benchmark", "learn", str(run), "--episodes", "1",
                                 "--num-envs", "2", "--run-dir", str(tmp_path / "b")])
    assert result.exit_code == 2, result.output
    assert ckpt.name in result.output and "different curriculum" in result.output
    assert "Traceback" not in result.output


RESTARTS = ["--set", "curriculum.restarts.share=0.5",
            "--set", "curriculum.restarts.min_tilt=0.0",
            "--set", "curriculum.restarts.max_speed=1.0",
            "--set", "curriculum.restarts.refresh_every=1"]


def test_restarts_are_logged_checkpointed_resumed_and_not_evaluated(tmp_path):
    run = tmp_path / "run"
    args = ["train-policy", *HAND, *RESTARTS, "--set", "policy.options.save_every=1"]
    result = runner.invoke(app, [*args, "--steps", "64", "--run-dir", str(run)])
    assert result.exit_code == 0, result.output
    rows = _rows(run)
    assert rows[-1]["restart_archive_size"] > 0
    archive = _trainer(run)["curriculum"]["restart_archive"]
    assert archive["size"] == rows[-1]["restart_archive_size"]
    result = runner.invoke(app, ["train-policy", "--resume", str(run), "--steps", "96", "--json"])
    assert result.exit_code == 0, result.output
    # the resumed run kept the archive it had and added to it
    assert _trainer(run)["curriculum"]["restart_archive"]["added"] > archive["added"]
    result = runner.invoke(app, ["benchmark", "learn", str(run), "--episodes", "2",
                                 "--num-envs", "2", "--json", "--run-dir", str(tmp_path / "b")])
    assert result.exit_code == 0, result.output


def test_a_window_below_the_number_of_copies_is_warned_about(tmp_path):
    result = runner.invoke(app, ["train-policy", *HAND, "--steps", "32",
                                 "--set", "curriculum.window=1",
                                 "--run-dir", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    assert "curriculum.window 1 is below num_envs 2" in result.output


def test_a_rounding_schedule_is_logged_checkpointed_and_evaluated_at_its_value(tmp_path):
    run = tmp_path / "run"
    schedule = ["--set", "curriculum.enabled=true", "--set", "curriculum.stages=[any]",
                "--set", "curriculum.start_angle=3.14159",
                "--set", "curriculum.schedule.option=rounding",
                "--set", "curriculum.schedule.values=[0.5,0.0]"]
    result = runner.invoke(app, ["train-policy", *HAND[:15], *schedule, "--steps", "64",
                                 "--set", "policy.options.save_every=2",
                                 "--run-dir", str(run)])
    assert result.exit_code == 0, result.output
    rows = _rows(run)
    assert rows and all(r["curriculum_rounding"] == 0.5 for r in rows)
    saved = _trainer(run)["curriculum"]
    assert saved["schedule_index"] == 0 and "schedule_outcomes" in saved
    result = runner.invoke(app, ["benchmark", "learn", str(run), "--episodes", "2",
                                 "--num-envs", "2", "--json", "--run-dir", str(tmp_path / "b")])
    assert result.exit_code == 0, result.output
    row = json.loads(result.stdout)["rows"][-1]
    assert row["curriculum"]["stage_name"] == "any (rounding 0.5)"
    # --resume continues the schedule where the checkpoint holds it (here moved on by hand)
    trainer = run / "checkpoints" / "last" / "trainer.json"
    state = json.loads(trainer.read_text())
    state["curriculum"]["schedule_index"] = 1
    trainer.write_text(json.dumps(state))
    result = runner.invoke(app, ["train-policy", "--resume", str(run), "--steps", "96",
                                 "--json"])
    assert result.exit_code == 0, result.output
    assert [r["curriculum_rounding"] for r in _rows(run) if r["step"] > 64] == [0.0]


def test_a_checkpoint_whose_schedule_does_not_fit_the_config_is_a_one_line_error(tmp_path):
    run = tmp_path / "run"
    schedule = ["--set", "curriculum.enabled=true", "--set", "curriculum.stages=[any]",
                "--set", "curriculum.start_angle=3.14159",
                "--set", "curriculum.schedule.option=rounding",
                "--set", "curriculum.schedule.values=[0.5,0.0]"]
    result = runner.invoke(app, ["train-policy", *HAND[:15], *schedule, "--steps", "32",
                                 "--run-dir", str(run)])
    assert result.exit_code == 0, result.output
    trainer = run / "checkpoints" / "last" / "trainer.json"
    state = json.loads(trainer.read_text())
    state["curriculum"]["schedule_index"] = 7
    trainer.write_text(json.dumps(state))
    result = runner.invoke(app, ["train-policy", "--resume", str(run), "--steps", "64"])
    assert result.exit_code == 2
    assert "schedule value 7" in result.output and "Traceback" not in result.output
