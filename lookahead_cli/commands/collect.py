"""``lookahead collect``: the flags of :func:`lookahead_cli.stages.collect.collect`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..stages.base import StageReport
from ..stages.collect import CollectConfig, merge_shards, resolve
from ..stages.collect import collect as collect_stage
from .common import Session, command
from .options import FROM_POLICY_RUN, as_str, field_option, flags
from .plan_eval import ElitesOpt, HorizonOpt, TrajectoriesOpt

PolicyRunOpt = field_option(CollectConfig, "policy_run", "--policy-run",
                            note="Its simulator and options are the default.")
TransitionsOpt = field_option(CollectConfig, "transitions", "--transitions")
NoiseOpt = field_option(CollectConfig, "noise", "--noise")
TeacherRunOpt = field_option(CollectConfig, "dynamics_run", "--dynamics-run",
                             note="Planner options: --horizon, --trajectories, --elites, "
                             "--set planner.options.NAME=VALUE.")
OutOpt = field_option(CollectConfig, "out", "--out")
NumEnvsOpt = field_option(CollectConfig, "num_envs", "--num-envs")
WorkersOpt = field_option(CollectConfig, "workers", "--workers")
MergeOpt = Annotated[Optional[list[Path]], typer.Option(
    "--merge", help="Merge these dataset shards (e.g. partial ones) into --out instead of "
    "collecting; repeatable.", show_default=False)]
ForceOpt = Annotated[bool, typer.Option("--force", help="Overwrite --out, write into a "
                                        "non-empty --run-dir.")]


@command("collect", plugins=("inherited_sim",), shortcuts=FROM_POLICY_RUN)
def collect(
    session: Session,
    policy_run: PolicyRunOpt = None,
    transitions: TransitionsOpt = None,
    dynamics_run: TeacherRunOpt = None,
    horizon: HorizonOpt = None,
    trajectories: TrajectoriesOpt = None,
    elites: ElitesOpt = None,
    noise: NoiseOpt = None,
    out: OutOpt = None,
    num_envs: NumEnvsOpt = None,
    workers: WorkersOpt = None,
    merge: MergeOpt = None,
    force: ForceOpt = False,
) -> StageReport:
    """Collect a transition dataset (HDF5) with an exploratory policy.

    Samples the trained policy of --policy-run (plus --noise); without --policy-run,
    uniform random actions in [-1, 1] (no trained policy needed); with --dynamics-run
    too, the planner's actions (PPO-MPC in that model; with an oracle run, the
    simulator-backed teacher, whose datasets are demonstrations for train-policy). With
    --workers K each worker writes a shard, merged at the end; after a Ctrl-C the
    partial shards are kept and `lookahead collect --merge SHARD ... --out FILE` merges
    them.
    """
    cfg = resolve(session.layers(flags({
        "policy_run": as_str(policy_run), "transitions": transitions, "noise": noise,
        "dynamics_run": as_str(dynamics_run), "horizon": horizon,
        "trajectories": trajectories, "elites": elites,
        "out": as_str(out), "num_envs": num_envs, "workers": workers})))
    if merge:
        return merge_shards(cfg, list(merge), session.run_dir, force)
    return collect_stage(cfg, session.run_dir, force)
