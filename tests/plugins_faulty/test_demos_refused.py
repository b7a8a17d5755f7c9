"""``train-policy --demos`` refuses demonstrations of another layout, and a policy plugin
that does not learn from them, in one line before a run directory exists."""

from __future__ import annotations

from typer.testing import CliRunner

from lookahead_cli.cli import app
from tests.ppo.test_demos import GYM, _collect

runner = CliRunner()


def test_demos_of_another_layout_or_for_a_plugin_without_cloning_are_refused(
        tmp_path, faulty):
    honest = tmp_path / "honest.h5"
    _collect("honest", honest, tmp_path)
    result = runner.invoke(app, ["train-policy", *GYM, "--steps", "32", "--demos",
                                 str(honest), "--run-dir", str(tmp_path / "r")])
    assert result.exit_code == 2
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith(f"error: layout of demos {honest} differs from the layout of "
                           "simulator 'gym'"), line
    assert not (tmp_path / "r").exists()  # refused before a run directory was made
    steady = runner.invoke(app, ["train-policy", "--sim", "honest", "--policy", "steady",
                                 "--steps", "32", "--demos", str(honest), "--run-dir",
                                 str(tmp_path / "s")])
    assert steady.exit_code == 2
    assert steady.stderr.strip().splitlines()[-1] == (
        "error: demos: policy plugin 'steady' does not learn from demonstrations")
