"""The ``lookahead`` command line."""

from __future__ import annotations

import typer

from . import __version__
from .commands import (
    benchmark,
    check,
    collect,
    fit_dynamics,
    generalize,
    plan_eval,
    plugins_cmd,
    reproduce,
    train_policy,
)

app = typer.Typer(
    name="lookahead",
    help="Model-Based Lookahead RL (PPO-MPC) for in-hand manipulation: train a PPO "
    "policy, collect transitions, fit a dynamics model, guide the policy with a "
    "short-horizon MPC and measure it against plain PPO.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

app.command("train-policy")(train_policy.train_policy)
app.command("collect")(collect.collect)
app.command("fit-dynamics")(fit_dynamics.fit_dynamics)
app.command("plan-eval")(plan_eval.plan_eval)
app.command("generalize")(generalize.generalize)
app.add_typer(benchmark.app, name="benchmark")
app.command("plugins")(plugins_cmd.plugins)
app.add_typer(check.app, name="check")
app.command("reproduce")(reproduce.reproduce)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"lookahead {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version."
    ),
) -> None:
    """Model-Based Lookahead RL for in-hand manipulation."""


def run() -> None:
    """Console-script entry point."""
    app()
