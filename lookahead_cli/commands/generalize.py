"""``lookahead generalize``: density, size and cross-object sweeps of PPO against PPO-MPC."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from ..sweeps.command import run_eval_sweep
from ..sweeps.generalize import GeneralizeConfig, plan, report
from ..sweeps.grid import parse_grid, parse_names
from ..sweeps.options import (
    GRID_HELP,
    AddressOpt,
    ExecutorOpt,
    RetriesOpt,
    WorkersOpt,
    sweep_flags,
)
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

ObjectsOpt = Annotated[Optional[str], typer.Option(
    "--object", help="Object evaluated, or A,B,... to sweep objects (default: the policy "
    "run's).", show_default=False)]
PolicyObjectOpt = Annotated[Optional[str], typer.Option(
    "--policy-object", help="Cross-object guiding: the shipped policy trained on this "
    "object, guided by each evaluated object's model.", show_default=False)]
ActuationOpt = Annotated[Optional[str], typer.Option(
    "--actuation", help="Actuation (sim.options.actuation) (default: the policy run's).",
    show_default=False)]
DensityOpt = Annotated[Optional[str], typer.Option(
    "--density", help=f"Density multipliers to sweep. {GRID_HELP}", show_default=False)]
SizeOpt = Annotated[Optional[str], typer.Option(
    "--size", help=f"Size multipliers to sweep. {GRID_HELP}", show_default=False)]
HorizonOpt = Annotated[Optional[int], typer.Option(
    "--horizon", help="H, imagined steps (default: 2).", show_default=False)]
TrajectoriesOpt = Annotated[Optional[int], typer.Option(
    "--trajectories", help="N, imagined trajectories per state (default: 1024).",
    show_default=False)]
ElitesOpt = Annotated[Optional[int], typer.Option(
    "--elites", help="E, best trajectories averaged (default: 2).", show_default=False)]
EpisodesOpt = Annotated[Optional[int], typer.Option(
    "--episodes", help="Episodes per method and value (default: 20).", show_default=False)]
NumEnvsOpt = Annotated[Optional[int], typer.Option(
    "--num-envs", help="Environment copies per cell (default: 4).", show_default=False)]


def generalize(
    object: ObjectsOpt = None,
    policy_object: PolicyObjectOpt = None,
    actuation: ActuationOpt = None,
    density: DensityOpt = None,
    size: SizeOpt = None,
    policy_run: PolicyRunOpt = None,
    dynamics_run: DynamicsRunOpt = None,
    horizon: HorizonOpt = None,
    trajectories: TrajectoriesOpt = None,
    elites: ElitesOpt = None,
    episodes: EpisodesOpt = None,
    num_envs: NumEnvsOpt = None,
    executor: ExecutorOpt = None,
    workers: WorkersOpt = None,
    address: AddressOpt = None,
    retries: RetriesOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, sim: SimOpt = None,
    planner: PlannerOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """PPO against PPO-MPC as the object changes: the paper's generalization tables.

    One sweep per run: --density GRID or --size GRID on one object, with the policy and
    model trained on the nominal object; or --object A,B with --policy-object P (the
    policy trained on P guided by each object's own model). Each value is a cell that
    runs PPO and PPO-MPC on the same seeds. Without --policy-run/--dynamics-run the
    shipped artifacts in examples/pretrained/<object>-<actuation>/ are used. Cells write
    <run>/cells/<id>.json; run again with the same --run-dir to skip finished cells.
    Writes report.md, report.json, results.csv, table.csv and generalize.png.
    """
    session = session_from("generalize", config=config, set_=set_, run_dir=run_dir,
                           seed=seed, device=device, json_out=json_out, debug=debug, sim=sim,
                           planner=planner)
    with session.guard():
        flags = {
            "object": parse_names(object, "--object") if object is not None else None,
            "policy_object": policy_object, "actuation": actuation,
            "density": parse_grid(density, "--density", positive=True)
            if density is not None else None,
            "size": parse_grid(size, "--size", positive=True) if size is not None else None,
            "policy_run": policy_run, "dynamics_run": dynamics_run,
            "planner.options.horizon": horizon, "planner.options.trajectories": trajectories,
            "planner.options.elites": elites, "episodes": episodes, "num_envs": num_envs,
            **sweep_flags(executor, workers, address, retries),
        }
        run_eval_sweep(session, GeneralizeConfig, flags, plan, report, _tag)


def _tag(cfg: GeneralizeConfig, sources, gplan) -> str:
    if gplan.swept == "object":
        return "objects"
    return f"{sources.objects[0]}-{gplan.swept}"
