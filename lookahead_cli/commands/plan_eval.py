"""``lookahead plan-eval``: the flags of :func:`lookahead_cli.stages.plan_eval.plan_eval`."""

from __future__ import annotations

from typing import Annotated

import typer

from ..stages.base import StageReport
from ..stages.plan_eval import PlanEvalConfig, resolve
from ..stages.plan_eval import plan_eval as plan_eval_stage
from .common import DynamicsRunOpt, PolicyRunOpt, Session, command
from .options import FROM_POLICY_RUN, as_str, field_option, flags

HorizonOpt = field_option(PlanEvalConfig, "planner.options.horizon", "--horizon")
TrajectoriesOpt = field_option(PlanEvalConfig, "planner.options.trajectories",
                               "--trajectories")
ElitesOpt = field_option(PlanEvalConfig, "planner.options.elites", "--elites")
EpisodesOpt = field_option(PlanEvalConfig, "episodes", "--episodes",
                           note="8 with the shipped artifacts.")
NumEnvsOpt = field_option(PlanEvalConfig, "num_envs", "--num-envs")
VideoOpt = Annotated[bool, typer.Option(
    "--video", help="Write episode.gif (PPO left, PPO-MPC right, same start).")]


@command("plan-eval", plugins=("planner",), shortcuts=FROM_POLICY_RUN)
def plan_eval(
    session: Session,
    policy_run: PolicyRunOpt = None,
    dynamics_run: DynamicsRunOpt = None,
    horizon: HorizonOpt = None,
    trajectories: TrajectoriesOpt = None,
    elites: ElitesOpt = None,
    episodes: EpisodesOpt = None,
    num_envs: NumEnvsOpt = None,
    video: VideoOpt = False,
) -> StageReport:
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
    return plan_eval_stage(resolve(session.layers(flags({
        "policy_run": as_str(policy_run), "dynamics_run": as_str(dynamics_run),
        "horizon": horizon, "trajectories": trajectories, "elites": elites,
        "episodes": episodes, "num_envs": num_envs, "video": video or None}))),
        session.run_dir)
