"""plan-eval, the stage library and a one-cell sweep give the same rows: one evaluation."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.stages.base import Layers
from lookahead_cli.stages.plan_eval import PlanEvalConfig, plan_eval, resolve
from tests.fakes.point import write_dynamics_run, write_policy_run

SETTINGS = ["--set", "planner.options.trajectories=32", "--set", "episodes=3",
            "--set", "num_envs=2", "--set", "timing_steps=0"]


def _steady(rows):
    """Rows without the fields that depend on the clock."""
    drop = ("seconds_per_step", "controller_seconds_per_step", "runtime_per_success_s",
            "density", "policy_object")
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


def test_the_command_the_library_and_a_one_cell_sweep_agree(tmp_path, fake_plugins, capsys):
    prun = write_policy_run(tmp_path / "policy", gain=0.15, std=0.6,
                            sim_options={"object": "cube", "max_episode_steps": 10})
    drun = write_dynamics_run(tmp_path / "dyn")
    runs = ["--policy-run", str(prun), "--dynamics-run", str(drun)]
    cli = CliRunner().invoke(app, ["plan-eval", *runs, *SETTINGS, "--run-dir",
                                   str(tmp_path / "cli"), "--json"])
    assert cli.exit_code == 0, cli.output
    by_cli = json.loads(cli.stdout.strip().splitlines()[-1])

    # the stage function: the same report, nothing printed on stdout
    sets = [SETTINGS[i + 1] for i in range(0, len(SETTINGS), 2)]
    report = plan_eval(resolve(Layers(sets=sets, flags={"policy_run": str(prun),
                                                        "dynamics_run": str(drun)})),
                       run_dir=tmp_path / "lib")
    assert capsys.readouterr().out == ""
    assert report.exit_code == 0 and report.status == "finished"
    assert report.run is not None and (tmp_path / "lib" / "report.json").is_file()
    assert _steady(report.data["rows"]) == _steady(by_cli["rows"])
    assert report.data["gain"] == by_cli["gain"]
    assert json.loads((tmp_path / "lib" / "report.json").read_text())["rows"] == \
        report.data["rows"]

    # a config built in Python, without any layers
    typed = plan_eval(PlanEvalConfig(policy_run=prun, dynamics_run=drun, episodes=3,
                                     num_envs=2, timing_steps=0,
                                     planner={"options": {"trajectories": 32}}),
                      run_dir=tmp_path / "typed")
    assert _steady(typed.data["rows"]) == _steady(by_cli["rows"])

    # a one-value density sweep at the nominal density runs the same evaluation
    sweep = CliRunner().invoke(app, ["generalize", *runs, *SETTINGS, "--density", "1",
                                     "--workers", "0", "--run-dir", str(tmp_path / "gen"),
                                     "--json"])
    assert sweep.exit_code == 0, sweep.output
    by_sweep = json.loads(sweep.stdout.strip().splitlines()[-1])
    assert _steady(by_sweep["rows"]) == _steady(by_cli["rows"])
