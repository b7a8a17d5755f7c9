"""``lookahead generalize``: the flags of :func:`lookahead_cli.stages.sweep.generalize`."""

from __future__ import annotations

import functools

from ..stages.base import StageReport
from ..stages.sweep import generalize as generalize_stage
from ..stages.sweep import resolve_generalize
from ..sweeps.generalize import GeneralizeConfig
from ..sweeps.grid import parse_grid, parse_names
from ..sweeps.options import GRID_HELP
from .common import DynamicsRunOpt, PolicyRunOpt, Session, command
from .options import FROM_POLICY_RUN, Grid, as_str, field_option, flags

#: The shortcuts a sweep takes as grids: objects by name, density and size multipliers.
OBJECT_GRID = Grid(parse_names, "A,B,... sweeps objects.")
MULTIPLIER_GRID = Grid(functools.partial(parse_grid, positive=True), GRID_HELP)
PolicyObjectOpt = field_option(GeneralizeConfig, "policy_object", "--policy-object",
                               note="Cross-object guiding: that policy is guided by each "
                               "evaluated object's model.")
HorizonOpt = field_option(GeneralizeConfig, "planner.options.horizon", "--horizon")
TrajectoriesOpt = field_option(GeneralizeConfig, "planner.options.trajectories",
                               "--trajectories")
ElitesOpt = field_option(GeneralizeConfig, "planner.options.elites", "--elites")
EpisodesOpt = field_option(GeneralizeConfig, "episodes", "--episodes",
                           note="Per method and value.")
NumEnvsOpt = field_option(GeneralizeConfig, "num_envs", "--num-envs", note="Per cell.")


@command("generalize", plugins=("inherited_sim", "planner"), sweep=True,
         shortcuts=FROM_POLICY_RUN, grid_model=GeneralizeConfig,
         grids={"object": OBJECT_GRID, "density": MULTIPLIER_GRID, "size": MULTIPLIER_GRID})
def generalize(
    session: Session,
    policy_object: PolicyObjectOpt = None,
    policy_run: PolicyRunOpt = None,
    dynamics_run: DynamicsRunOpt = None,
    horizon: HorizonOpt = None,
    trajectories: TrajectoriesOpt = None,
    elites: ElitesOpt = None,
    episodes: EpisodesOpt = None,
    num_envs: NumEnvsOpt = None,
) -> StageReport:
    """PPO against PPO-MPC as the object changes: the paper's generalization tables.

    One sweep per run: --density GRID or --size GRID on one object, with the policy and
    model trained on the nominal object; or --object A,B with --policy-object P (the
    policy trained on P guided by each object's own model). Each value is a cell that
    runs PPO and PPO-MPC on the same seeds. Without --policy-run/--dynamics-run the
    shipped artifacts in examples/pretrained/<object>-<actuation>/ are used. Cells write
    <run>/cells/<id>.json; run again with the same --run-dir to skip finished cells.
    Writes report.md, report.json, results.csv, table.csv and generalize.png.
    """
    return generalize_stage(resolve_generalize(session.layers(flags({
        "policy_run": as_str(policy_run), "dynamics_run": as_str(dynamics_run),
        "horizon": horizon, "trajectories": trajectories, "elites": elites,
        "episodes": episodes, "num_envs": num_envs, "policy_object": policy_object}))),
        session.run_dir)
