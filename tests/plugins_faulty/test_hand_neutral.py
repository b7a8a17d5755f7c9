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


def help_of(*command: str) -> str:
    result = runner.invoke(app, [*command, "--help"], terminal_width=200)
    assert result.exit_code == 0, result.output
    return result.stdout


def test_shortcut_flags_come_from_the_installed_simulators(faulty):
    # the hand simulators declare --object ...; the test-only one --arena; each flag's
    # help names the simulators that have it, on every command that takes a simulator
    for command in (["train-policy"], ["collect"], ["plan-eval"], ["generalize"],
                    ["benchmark", "sim"]):
        text = " ".join(help_of(*command).split())
        assert "--arena" in text and "(simulators: honest)" in text, command
        assert "--object" in text and "mujoco, pybullet" in text, command
    # a field a simulator's options lack is no flag (badshortcut declares "walls")
    assert "--walls" not in help_of("collect")
    # fit-dynamics takes no simulator: no shortcut flags
    fit = help_of("fit-dynamics")
    assert "--arena" not in fit and "--object" not in fit


def test_a_shortcut_flag_sets_the_simulators_field(faulty, tmp_path):
    ok = runner.invoke(app, ["collect", "--sim", "honest", "--arena", "3.5",
                             "--transitions", "20", "--num-envs", "2", "--out",
                             str(tmp_path / "d.h5"), "--run-dir", str(tmp_path / "c"),
                             "--device", "cpu", "--json"])
    assert ok.exit_code == 0, ok.output
    resolved = (tmp_path / "c" / "config.yaml").read_text()
    assert "arena: 3.5" in resolved
    # the same flag given to a simulator that lacks the field: its own fields listed
    bad = runner.invoke(app, ["collect", "--sim", "pybullet", "--arena", "3.5",
                              "--transitions", "20", "--run-dir", str(tmp_path / "p")])
    assert bad.exit_code == 2
    assert bad.stderr.strip().splitlines()[-1].startswith(
        "error: sim.options.arena: unknown field (sim.options has: ")


def test_a_wrong_shortcut_declaration_is_a_failed_check(faulty):
    from lookahead_cli.registry import shortcut_problems

    result = runner.invoke(app, ["check", "sim", "badshortcut"])
    assert result.exit_code == 2
    line = [x for x in result.stderr.splitlines() if "check shortcuts failed" in x]
    assert line and "shortcut 'walls' is not a field of ReachOptions" in line[0], \
        result.output

    class NoHelp(faulty_sim_class()):
        shortcuts = ("max_episode_steps", "arena", "arena")

    problems = shortcut_problems(NoHelp)
    assert any("name a field twice" in p for p in problems), problems


def faulty_sim_class():
    import lookahead_faulty_plugins as mod

    return mod.HonestSim
