"""``lookahead check``: the flags of :mod:`lookahead_cli.plugin_check` (simulators,
dynamics models, policies, planners) and their report.

One line on stderr per failed check (naming the check and the plugin with its
distribution) and exit code 2; a table when every check passes (or is skipped, with the
reason). ``--json`` prints the whole report; ``--debug`` the tracebacks of the plugin's
exceptions.
"""

from __future__ import annotations

import json
import sys
import traceback
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from ..console import err_console, out_console
from ..plugin_check import (
    CheckDynamicsConfig,
    CheckPlannerConfig,
    CheckPolicyConfig,
    CheckReport,
    CheckSimConfig,
    check_dynamics_layers,
    check_planner_layers,
    check_policy_layers,
    check_sim_layers,
)
from .common import ConfigOpt, DebugOpt, JsonOpt, SetOpt, session_from
from .options import field_option

app = typer.Typer(help="Check that an installed plugin keeps its contract (run this on "
                  "your own plugin before using it).", no_args_is_help=True,
                  rich_markup_mode=None)

NameArg = Annotated[str, typer.Argument(help="Entry-point name of the plugin.",
                                        show_default=False)]
NumEnvsOpt = field_option(CheckSimConfig, "num_envs", "--num-envs")
StepsOpt = field_option(CheckSimConfig, "steps", "--steps")
SimSeedOpt = field_option(CheckSimConfig, "seed", "--seed")
LayoutSimOpt = field_option(CheckDynamicsConfig, "sim.name", "--sim")
DynSeedOpt = field_option(CheckDynamicsConfig, "seed", "--seed")
PolicySimOpt = field_option(CheckPolicyConfig, "sim.name", "--sim")
PolicyStepsOpt = field_option(CheckPolicyConfig, "steps", "--steps")
PolicySeedOpt = field_option(CheckPolicyConfig, "seed", "--seed")
PlannerSimOpt = field_option(CheckPlannerConfig, "sim.name", "--sim")
PlannerSeedOpt = field_option(CheckPlannerConfig, "seed", "--seed")


def check_sim(
    name: NameArg,
    num_envs: NumEnvsOpt = None, steps: StepsOpt = None, seed: SimSeedOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Check a simulator plugin: shapes, dtypes, finiteness; reward, success and
    terminated against its task; final_state on autoreset; goals; episode statistics;
    same seed, same trajectories. Options: --set sim.options.FIELD=VALUE."""
    session = session_from("check", config=config, set_=set_, json_out=json_out,
                           debug=debug, seed=seed)
    with session.guard():
        layers = session.layers({"sim.name": name, "num_envs": num_envs, "steps": steps})
        _show(check_sim_layers(layers), json_out, debug)


def check_dynamics(
    name: NameArg,
    sim: LayoutSimOpt = None, seed: DynSeedOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Check a dynamics plugin on a simulator's layout: create keeps the layout; predict
    is finite, deterministic and row-independent; save then load predicts the same.
    Options: --set dynamics.options.FIELD=VALUE."""
    session = session_from("check", config=config, set_=set_, json_out=json_out,
                           debug=debug, seed=seed)
    with session.guard():
        layers = session.layers({"dynamics.name": name, "sim.name": sim})
        _show(check_dynamics_layers(layers), json_out, debug)


def check_policy(
    name: NameArg,
    sim: PolicySimOpt = None, steps: PolicyStepsOpt = None, seed: PolicySeedOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Check a policy plugin on a simulator: train a few steps; act gives finite
    actions in [-1, 1] (repeatable when deterministic); distribution_and_value gives
    values and samples of the right shapes; save then load acts the same. Options:
    --set policy.options.FIELD=VALUE."""
    session = session_from("check", config=config, set_=set_, json_out=json_out,
                           debug=debug, seed=seed)
    with session.guard():
        layers = session.layers({"policy.name": name, "sim.name": sim, "steps": steps})
        _show(check_policy_layers(layers), json_out, debug)


def check_planner(
    name: NameArg,
    sim: PlannerSimOpt = None, seed: PlannerSeedOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Check a planner plugin on a simulator's task and states, with a stand-in policy
    and the no-change model: plan gives finite actions in [-1, 1]; one seed plans alike;
    reset works. Options: --set planner.options.FIELD=VALUE."""
    session = session_from("check", config=config, set_=set_, json_out=json_out,
                           debug=debug, seed=seed)
    with session.guard():
        layers = session.layers({"planner.name": name, "sim.name": sim})
        _show(check_planner_layers(layers), json_out, debug)


app.command("sim")(check_sim)
app.command("dynamics")(check_dynamics)
app.command("policy")(check_policy)
app.command("planner")(check_planner)


def _show(report: CheckReport, json_out: bool, debug: bool) -> None:
    if json_out:
        sys.stdout.write(json.dumps(report.to_dict()) + "\n")
    for result in report.failures:
        if debug and result.error is not None:
            err_console.print("".join(traceback.format_exception(result.error)),
                              highlight=False, markup=False)
    for line in report.lines():
        err_console.print(f"[bold red]error:[/] {escape(line)}", highlight=False,
                          soft_wrap=True)
    if not report.ok:
        raise typer.Exit(code=2)
    if not json_out:
        table = Table(title=f"{report.plugin}: every check passed", title_justify="left")
        for col in ("check", "result", "detail"):
            table.add_column(col, overflow="fold")
        for r in report.results:
            table.add_row(r.name, r.status, r.detail)
        out_console.print(table)
