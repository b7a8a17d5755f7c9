"""Generic commands on a simulator without objects or actuation: reports without hand
words, hand flags refused with the simulator's own fields."""

from __future__ import annotations

from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.data.schema import sim_summary

runner = CliRunner()


def test_sim_summary_names_only_the_options_a_simulator_has():
    assert sim_summary("honest", {"arena": 1.0}) == "honest"
    assert sim_summary("pybullet", {"object": "egg", "actuation": "under", "density": 2.0,
                                    "size": 1.0, "seed": 3}) == \
        "pybullet (object egg, actuation under, density 2.0, size 1.0)"


def test_collect_and_fit_reports_without_hand_words(faulty, tmp_path):
    data = tmp_path / "d.h5"
    col = runner.invoke(app, ["collect", "--sim", "honest", "--transitions", "200",
                              "--num-envs", "2", "--out", str(data), "--run-dir",
                              str(tmp_path / "col"), "--device", "cpu"])
    assert col.exit_code == 0, col.output
    fit = runner.invoke(app, ["fit-dynamics", "--dataset", str(data), "--dynamics", "exact",
                              "--run-dir", str(tmp_path / "fit"), "--device", "cpu"])
    assert fit.exit_code == 0, fit.output
    for path in (tmp_path / "col" / "report.md", tmp_path / "fit" / "report.md"):
        text = path.read_text()
        assert "honest" in text
        for word in ("object", "actuation", "None", "density"):
            assert word not in text, (path.name, word)


def test_a_hand_flag_on_a_simulator_without_it_lists_the_simulators_fields(faulty,
                                                                          tmp_path):
    result = runner.invoke(app, ["collect", "--sim", "honest", "--object", "egg",
                                 "--transitions", "10", "--run-dir", str(tmp_path / "c")])
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines()[-1] == (
        "error: sim.options.object: unknown field (sim.options has: max_episode_steps, "
        "arena, fail_after, success_radius)")
