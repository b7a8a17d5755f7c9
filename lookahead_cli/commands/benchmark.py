"""``lookahead benchmark``: figures that matter, printed (never asserted)."""

from __future__ import annotations

import typer

from ..errors import NotYetAvailable
from . import bench_planner, bench_sim, bench_train
from .common import DebugOpt, JsonOpt, session_from

app = typer.Typer(help="Benchmarks that print figures: sim, train, planner, cost.",
                  no_args_is_help=True)


def _not_yet(name: str, json_out: bool, debug: bool) -> None:
    session = session_from(f"benchmark-{name}", json_out=json_out, debug=debug)
    with session.guard():
        raise NotYetAvailable(f"benchmark {name} is not built yet")


app.command("sim")(bench_sim.sim)
app.command("train")(bench_train.train)
app.command("planner")(bench_planner.planner)


@app.command("cost")
def cost(json_out: JsonOpt = False, debug: DebugOpt = False) -> None:
    """Seconds per step and runtime per success of PPO and PPO-MPC over (H, N, E)."""
    _not_yet("cost", json_out, debug)
