"""``lookahead benchmark``: figures that matter, printed (never asserted)."""

from __future__ import annotations

import typer

from ..stages.sweep import cost as cost_stage
from ..stages.sweep import resolve_cost
from ..sweeps.cost import CostConfig
from ..sweeps.grid import parse_grid
from . import bench_learn, bench_planner, bench_sim, bench_train
from .common import DynamicsRunOpt, PolicyRunOpt, Session, command
from .generalize import OBJECT_GRID, EpisodesOpt, NumEnvsOpt
from .options import FROM_POLICY_RUN, as_str, flags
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
@command("benchmark-cost", plugins=("inherited_sim", "planner"), sweep=True,
         shortcuts=FROM_POLICY_RUN, grid_model=CostConfig, grids={"object": OBJECT_GRID})
def cost(
    session: Session,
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
    layers = session.layers({
        **flags(grids, grid=tuple(grids)),
        **flags({"policy_run": as_str(policy_run),
                 "dynamics_run": as_str(dynamics_run), "episodes": episodes,
                 "num_envs": num_envs, "timing_steps": timing_steps})})
    session.show(cost_stage(resolve_cost(layers), session.run_dir))
