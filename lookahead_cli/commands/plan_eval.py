"""``lookahead plan-eval``: the flags of :func:`lookahead_cli.stages.evaluate.plan_eval`."""

from __future__ import annotations

from typing import Annotated

import typer

from ..stages.evaluate import PlanEvalConfig
from ..stages.evaluate import plan_eval as plan_eval_stage
from .common import (
    ActuationOpt,
    ConfigOpt,
    DebugOpt,
    DeviceOpt,
    DynamicsRunOpt,
    JsonOpt,
    ObjectOpt,
    PlannerOpt,
    PolicyRunOpt,
    RunDirOpt,
    SeedOpt,
    SetOpt,
    session_from,
)
from .options import as_str, field_option, flags

HorizonOpt = field_option(PlanEvalConfig, "planner.options.horizon", "--horizon")
TrajectoriesOpt = field_option(PlanEvalConfig, "planner.options.trajectories",
                               "--trajectories")
ElitesOpt = field_option(PlanEvalConfig, "planner.options.elites", "--elites")
EpisodesOpt = field_option(PlanEvalConfig, "episodes", "--episodes",
                           note="8 with the shipped artifacts.")
NumEnvsOpt = field_option(PlanEvalConfig, "num_envs", "--num-envs")
VideoOpt = Annotated[bool, typer.Option(
    "--video", help="Write episode.gif (PPO left, PPO-MPC right, same start).")]


def plan_eval(
    object: ObjectOpt = None,
    actuation: ActuationOpt = None,
    policy_run: PolicyRunOpt = None,
    dynamics_run: DynamicsRunOpt = None,
    horizon: HorizonOpt = None,
    trajectories: TrajectoriesOpt = None,
    elites: ElitesOpt = None,
    episodes: EpisodesOpt = None,
    num_envs: NumEnvsOpt = None,
    video: VideoOpt = False,
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, planner: PlannerOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Run PPO and PPO-MPC on the same seeds, starts and goals; print the paper's table.

    The simulator and its options come from the policy run; --object and --set
    sim.options.NAME=VALUE lay changes over them. Without --policy-run and
    --dynamics-run it uses the shipped artifacts examples/pretrained/<object>-<actuation>/
    (root: $LOOKAHEAD_PRETRAINED if set; cube and full by default) with 8 episodes per
    method unless --episodes is given. PPO acts with its mean action
    (ppo_deterministic); PPO-MPC plans with the lookahead planner. Writes report.md,
    report.json, results.csv, episodes.csv and plan_eval.png (and episode.gif with
    --video) into the run directory.
    """
    session = session_from("plan-eval", config=config, set_=set_, run_dir=run_dir, seed=seed,
                           device=device, json_out=json_out, debug=debug, planner=planner)
    with session.guard():
        layers = session.layers(flags({
            "object": object, "actuation": actuation,
            "policy_run": as_str(policy_run), "dynamics_run": as_str(dynamics_run),
            "horizon": horizon, "trajectories": trajectories, "elites": elites,
            "episodes": episodes, "num_envs": num_envs, "video": video or None}))
        session.show(plan_eval_stage(layers, run_dir))

