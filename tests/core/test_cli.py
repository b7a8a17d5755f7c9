"""The CLI frame: --help of every subcommand and one-line errors with exit code 2."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from lookahead_cli.cli import app
from tests.conftest import FAKE_SIM

runner = CliRunner()

COMMANDS = [
    ["train-policy"], ["collect"], ["fit-dynamics"], ["plan-eval"], ["generalize"],
    ["benchmark"], ["benchmark", "sim"], ["benchmark", "train"], ["benchmark", "planner"],
    ["benchmark", "cost"], ["plugins"], ["reproduce"],
]


def test_top_level_help_lists_every_subcommand():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for name in ("train-policy", "collect", "fit-dynamics", "plan-eval", "generalize",
                 "benchmark", "plugins", "reproduce"):
        assert name in result.output


@pytest.mark.parametrize("cmd", COMMANDS, ids=" ".join)
def test_every_subcommand_has_help(cmd):
    result = runner.invoke(app, [*cmd, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage:" in result.output


@pytest.mark.parametrize("cmd", [c for c in COMMANDS if c[0] in
                                 ("train-policy", "collect", "fit-dynamics", "plan-eval",
                                  "generalize")], ids=" ".join)
def test_run_commands_take_the_common_options(cmd):
    out = runner.invoke(app, [*cmd, "--help"], terminal_width=200).output
    for opt in ("--config", "--set", "--run-dir", "--seed", "--device", "--json", "--debug"):
        assert opt in out, f"{cmd} lacks {opt}"


def one_line_error(result) -> str:
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.output
    return lines[0]


def test_unknown_plugin_name_lists_available():
    line = one_line_error(runner.invoke(app, ["train-policy", "--sim", "nosuch"]))
    assert "unknown simulator plugin 'nosuch'" in line and "pybullet" in line


def test_unknown_set_path():
    line = one_line_error(runner.invoke(app, ["train-policy", "--set", "bogus.field=1"]))
    assert "unknown field 'bogus.field'" in line


def test_bad_value_is_field_value_reason():
    line = one_line_error(runner.invoke(app, ["train-policy", "--set", "num_envs=-3"]))
    assert "num_envs: -3: " in line


def test_missing_config_file(tmp_path):
    line = one_line_error(runner.invoke(app, ["train-policy", "--config",
                                              str(tmp_path / "none.yaml")]))
    assert "config file not found" in line


def test_broken_plugin_and_duplicates(install_dist):
    install_dist("broken-sim", "0.9", {"lookahead.simulators": {"broken": "brk_mod:F"}},
                 {"brk_mod": "import nonexistent_dependency_xyz\n"})
    line = one_line_error(runner.invoke(app, ["train-policy", "--sim", "broken"]))
    assert "broken-sim 0.9" in line and "nonexistent_dependency_xyz" in line
    install_dist("twin-a", "1.0", {"lookahead.simulators": {"twin": "twa:FakeSim"}},
                 {"twa": FAKE_SIM})
    install_dist("twin-b", "2.0", {"lookahead.simulators": {"twin": "twb:FakeSim"}},
                 {"twb": FAKE_SIM})
    line = one_line_error(runner.invoke(app, ["train-policy", "--sim", "twin"]))
    assert "twin-a 1.0" in line and "twin-b 2.0" in line


def test_plugin_option_validation(install_dist):
    install_dist("opt-sim", "0.1", {"lookahead.simulators": {"optsim": "optsim_mod:FakeSim"}},
                 {"optsim_mod": FAKE_SIM})
    line = one_line_error(runner.invoke(app, ["train-policy", "--sim", "optsim", "--set",
                                              "sim.options.density=-1"]))
    assert "sim.options.density: -1: " in line


def test_debug_shows_traceback():
    result = runner.invoke(app, ["train-policy", "--sim", "nosuch", "--debug"])
    assert result.exit_code != 0 and result.exception is not None


def test_plugins_table_and_one_plugin(install_dist):
    install_dist("tbl-sim", "4.5", {"lookahead.simulators": {"tblsim": "tbl_mod:FakeSim"}},
                 {"tbl_mod": FAKE_SIM})
    result = runner.invoke(app, ["plugins", "--json"])
    assert result.exit_code == 0, result.output
    import json

    rows = json.loads(result.stdout)["plugins"]
    mine = [r for r in rows if r["name"] == "tblsim"][0]
    assert mine == {"group": "lookahead.simulators", "name": "tblsim",
                    "distribution": "tbl-sim", "version": "4.5",
                    "summary": "A fake simulator for tests.", "status": "ok"}
    result = runner.invoke(app, ["plugins", "tblsim", "--json"])
    opts = {r["option"]: r for r in json.loads(result.stdout)["options"]}
    assert opts["density"]["default"] == 1.0 and opts["density"]["description"]
    line = one_line_error(runner.invoke(app, ["plugins", "nosuch"]))
    assert "unknown plugin 'nosuch'" in line
