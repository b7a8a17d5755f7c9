"""``lookahead benchmark``: figures that matter, printed (never asserted)."""

from __future__ import annotations

import typer

from ..stages.sweep import cost as cost_stage
from ..stages.sweep import resolve_cost
from ..sweeps.grid import parse_grid, parse_names
from . import bench_learn, bench_planner, bench_sim, bench_train
from .common import (
    ActuationOpt,
    DynamicsRunOpt,
    PolicyRunOpt,
    Session,
    command,
)
from .generalize import EpisodesOpt, NumEnvsOpt, ObjectsOpt
from .options import as_str, flags
from .sweep_flags import (
    ElitesGridOpt,
    HorizonGridOpt,
    TimingStepsOpt,
    TrajectoriesGridOpt,
)

app = typer.Typer(help="Benchmarks that print figures: sim, train, planner, cost, learn.",
                  no_args_is_help=True, rich_markup_mode=None)


app.command("sim")(bench_sim.sim)
app.command("train")(bench_train.train)
app.command("planner")(bench_planner.planner)
app.command("learn")(bench_learn.learn)


@app.command("cost")
@command("benchmark-cost", plugins=("inherited_sim", "planner"), sweep=True)
def cost(
    session: Session,
    object: ObjectsOpt = None,
    actuation: ActuationOpt = None,
    policy_run: PolicyRunOpt = None,
    dynamics_run: DynamicsRunOpt = None,
    horizon: HorizonGridOpt = None,
    trajectories: TrajectoriesGridOpt = None,
    elites: ElitesGridOpt = None,
    episodes: EpisodesOpt = None,
    num_envs: NumEnvsOpt = None,
    timing_steps: TimingStepsOpt = None,
) -> None:
    """Seconds per step and runtime per success of PPO and PPO-MPC over (H, N, E).

    Per object: one PPO cell and one PPO-MPC cell per (H, N, E), on the same seeds;
    seconds per step are timed with one environment (controller plus simulator), and
    each setting's reward gain over PPO is plotted against its cost with the Pareto
    front marked. Cells run one at a time by default (--workers 1) so that timings do
    not compete; run again with the same --run-dir to skip finished cells. Writes
    report.md, report.json, results.csv and cost.png.
    """
    grids = {name: parse_grid(value, f"--{name}", integer=True, positive=True)
             if value is not None else None
             for name, value in (("horizon", horizon), ("trajectories", trajectories),
                                 ("elites", elites))}
    objects = parse_names(object, "--object") if object is not None else None
    layers = session.layers({
        **flags({"object": objects, **grids}, grid=("object", *grids)),
        **flags({"actuation": actuation, "policy_run": as_str(policy_run),
                 "dynamics_run": as_str(dynamics_run), "episodes": episodes,
                 "num_envs": num_envs, "timing_steps": timing_steps})})
    session.show(cost_stage(resolve_cost(layers), session.run_dir))
