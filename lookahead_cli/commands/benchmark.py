"""``lookahead benchmark``: figures that matter, printed (never asserted)."""

from __future__ import annotations

import typer

from ..errors import NotYetAvailable
from ..sweeps import cost as sweep_cost
from ..sweeps.command import run_eval_sweep
from ..sweeps.grid import parse_grid, parse_names
from ..sweeps.options import (
    AddressOpt,
    ElitesGridOpt,
    ExecutorOpt,
    HorizonGridOpt,
    RetriesOpt,
    TimingStepsOpt,
    TrajectoriesGridOpt,
    WorkersOpt,
    sweep_flags,
)
from . import bench_planner, bench_sim, bench_train
from .common import (
    ConfigOpt,
    DebugOpt,
    DeviceOpt,
    DynamicsRunOpt,
    JsonOpt,
    PlannerOpt,
    PolicyRunOpt,
    RunDirOpt,
    SeedOpt,
    SetOpt,
    SimOpt,
    session_from,
)
from .generalize import ActuationOpt, EpisodesOpt, NumEnvsOpt, ObjectsOpt

app = typer.Typer(help="Benchmarks that print figures: sim, train, planner, cost.",
                  no_args_is_help=True, rich_markup_mode=None)


def _not_yet(name: str, json_out: bool, debug: bool) -> None:
    session = session_from(f"benchmark-{name}", json_out=json_out, debug=debug)
    with session.guard():
        raise NotYetAvailable(f"benchmark {name} is not built yet")


app.command("sim")(bench_sim.sim)
app.command("train")(bench_train.train)
app.command("planner")(bench_planner.planner)


@app.command("cost")
def cost(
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
    executor: ExecutorOpt = None,
    workers: WorkersOpt = None,
    address: AddressOpt = None,
    retries: RetriesOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, sim: SimOpt = None,
    planner: PlannerOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Seconds per step and runtime per success of PPO and PPO-MPC over (H, N, E).

    Per object: one PPO cell and one PPO-MPC cell per (H, N, E), on the same seeds;
    seconds per step are timed with one environment (controller plus simulator), and
    each setting's reward gain over PPO is plotted against its cost with the Pareto
    front marked. Cells run one at a time by default (--workers 1) so that timings do
    not compete; run again with the same --run-dir to skip finished cells. Writes
    report.md, report.json, results.csv and cost.png.
    """
    session = session_from("benchmark-cost", config=config, set_=set_, run_dir=run_dir,
                           seed=seed, device=device, json_out=json_out, debug=debug, sim=sim,
                           planner=planner)
    with session.guard():
        grids = {name: parse_grid(value, f"--{name}", integer=True, positive=True)
                 if value is not None else None
                 for name, value in (("horizon", horizon), ("trajectories", trajectories),
                                     ("elites", elites))}
        flags = {"object": parse_names(object, "--object") if object is not None else None,
                 "actuation": actuation, "policy_run": policy_run,
                 "dynamics_run": dynamics_run, "episodes": episodes, "num_envs": num_envs,
                 "timing_steps": timing_steps, **grids,
                 **sweep_flags(executor, workers, address, retries)}
        run_eval_sweep(session, sweep_cost.CostConfig, flags, sweep_cost.plan,
                       sweep_cost.report, lambda cfg, sources, cplan: "-".join(
                           map(str, sources.objects)))
