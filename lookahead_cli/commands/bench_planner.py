"""``lookahead benchmark planner``: milliseconds per planning decision against a roofline.

For each (N, H) the Model-Based Lookahead planner decides for ``envs`` real states (one
by default) on ``torch_threads`` CPU threads (one by default). Each row holds
``ms_per_decision`` (median), ``roofline_ms`` (the same matrix products replayed as
plain torch calls, measured in the same run; see :mod:`lookahead_cli.planning.bench`)
and their ``ratio``. With ``--autocast both`` every (N, H) is measured in float32 and in
bfloat16 autocast, and the bf16 row says how far its chosen actions moved.

Networks: the trained ones with ``--policy-run``/``--dynamics-run``; otherwise the
default untrained networks of the selected plugins where a plugin can build one
(``DynamicsPlugin.create``; a policy plugin's optional
``create(obs_size, action_size, options, device)``), else random-weight stand-ins of
documented sizes. The report names which was used.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import torch
import typer
from pydantic import Field

from ..artifacts import load_dynamics_run, load_policy_run
from ..config import CommandConfig, DynamicsChoice, PolicyChoice, SimulatorChoice, load_choice
from ..contracts import Task
from ..errors import UserError
from ..planning import bench
from ..planning.lookahead import LookaheadPlanner
from ..planning.plugin import PPO_GAMMA
from .common import (
    DynamicsRunOpt,
    PolicyRunOpt,
    Session,
    command,
    err_console,
)
from .options import field_option, flags

QUICK = {"trajectories": [256, 1024], "horizon": [2]}


class BenchPlannerConfig(CommandConfig):
    """Config of ``benchmark planner``."""

    sim: SimulatorChoice = Field(default_factory=SimulatorChoice, description="Simulator "
                                 "whose task (reward, observation) is planned with; no "
                                 "simulator is started.")
    policy: PolicyChoice = Field(default_factory=PolicyChoice, description="Policy plugin "
                                 "whose default network is timed.")
    dynamics: DynamicsChoice = Field(default_factory=DynamicsChoice, description="Dynamics "
                                     "plugin whose default model is timed.")
    trajectories: list[int] = Field([256, 1024, 4096], min_length=1, description="N values.")
    horizon: list[int] = Field([2, 5, 20], min_length=1, description="H values.")
    elites: int = Field(2, ge=1, description="E (paper: 2); capped at N.")
    envs: int = Field(1, ge=1, description="Real states planned for per decision.")
    bootstrap: Literal["after_horizon", "last_step"] = Field(
        "after_horizon", description="The planner's bootstrap state (last_step saves one "
        "policy pass).")
    autocast: Literal["none", "bf16", "both"] = Field("none", description="Precision of "
                                                      "the networks: float32, bf16, or both.")
    torch_threads: int = Field(1, ge=1, description="torch CPU threads (torch.set_num_threads).")
    min_time_s: float = Field(0.3, gt=0, description="Time each measurement for at least "
                              "this long (median of the calls).")
    standin_policy_units: list[int] = Field(
        list(bench.STANDIN_POLICY_UNITS), min_length=1,
        description="Trunk of the stand-in actor-critic, used when the policy plugin cannot "
        "build an untrained network (default: the ppo plugin's trunk_units).")
    standin_dynamics_units: list[int] = Field(
        list(bench.STANDIN_DYNAMICS_UNITS), min_length=1,
        description="Hidden layers of the stand-in dynamics MLP, used when no dynamics "
        "plugin loads.")


TrajectoriesOpt = field_option(BenchPlannerConfig, "trajectories", "--trajectories",
                               kind=list[int], note="Repeatable.")
HorizonOpt = field_option(BenchPlannerConfig, "horizon", "--horizon", kind=list[int],
                          note="Repeatable.")
AutocastOpt = field_option(BenchPlannerConfig, "autocast", "--autocast")


@command("benchmark-planner", common=("config", "set_"))
def planner(
    session: Session,
    quick: Annotated[bool, typer.Option("--quick", help="Only N in {256, 1024} and H = 2.")]
    = False,
    trajectories: TrajectoriesOpt = None,
    horizon: HorizonOpt = None,
    autocast: AutocastOpt = None,
    policy_run: PolicyRunOpt = None, dynamics_run: DynamicsRunOpt = None,
) -> None:
    """Milliseconds per planning decision over (N, H) against a matmul roofline."""
    given: dict[str, Any] = {"autocast": autocast, "trajectories": trajectories or None,
                             "horizon": horizon or None}
    if quick:
        for key, value in QUICK.items():
            given[key] = given[key] or value
    resolved = session.resolve(BenchPlannerConfig, flags=flags(
        given, grid=("trajectories", "horizon")), load_plugins=False)
    cfg = resolved.config
    if cfg.device == "cuda":
        raise UserError("benchmark planner measures CPU threads; use --set device=cpu")
    torch.set_num_threads(cfg.torch_threads)
    device = torch.device("cpu")
    task, policy, dynamics, networks = _networks(cfg, policy_run, dynamics_run, device)
    report = {"threads": cfg.torch_threads, "envs": cfg.envs, "elites": cfg.elites,
              "bootstrap": cfg.bootstrap,
              "device": "cpu", "torch": torch.__version__,
              "cpu_capability": torch.backends.cpu.get_cpu_capability(),
              "networks": networks, "rows": []}
    modes = ["none", "bf16"] if cfg.autocast == "both" else [cfg.autocast]
    for n in cfg.trajectories:
        for h in cfg.horizon:
            reference = None
            for mode in modes:
                row, details = _measure(cfg, task, policy, dynamics, n, h, mode, device)
                if mode == "bf16" and reference is not None:
                    row.update(_action_change(reference, details))
                reference = details if mode == "none" else reference
                report["rows"].append(row)
                err_console.print(
                    f"N={n:5d} H={h:3d} {mode:4s}: {row['ms_per_decision']:9.2f} ms, "
                    f"roofline {row['roofline_ms']:9.2f} ms, x{row['ratio']:.2f}",
                    highlight=False)
    session.finish(None, report, _markdown(report))


def _task(cfg: BenchPlannerConfig) -> tuple[Task, str]:
    try:
        _entry, factory, options = load_choice(cfg.sim, prefix="sim")
        return factory.make_task(options), f"{cfg.sim.name} plugin task"
    except UserError as exc:
        from ..task.inhand import InHandTask, InHandTaskOptions

        task = InHandTask(InHandTaskOptions(), lower=[0.0] * 17, upper=[1.57] * 17,
                          action_size=17, spawn_position=[0.0, 0.0, 0.1])
        return task, f"stand-in in-hand task (17 joints, limits 0..1.57; {exc})"


def _networks(cfg: BenchPlannerConfig, policy_run: Path | None, dynamics_run: Path | None,
              device: torch.device) -> tuple[Task, Any, Any, dict[str, Any]]:
    if policy_run is not None:
        prun = load_policy_run(policy_run, device)
        _e, sim_factory, sim_opts = load_choice(prun.sim, prefix="sim")
        task, task_note = sim_factory.make_task(sim_opts), f"policy run's {prun.sim.name} task"
        policy, p_note = prun.policy, f"trained: {prun.path}"
    else:
        task, task_note = _task(cfg)
        policy, p_note = _default_policy(cfg, task, device)
    if dynamics_run is not None:
        drun = load_dynamics_run(dynamics_run, device)
        dynamics, d_note = drun.model, f"trained: {drun.path}"
    else:
        dynamics, d_note = _default_dynamics(cfg, task, device)
    networks = {
        "task": task_note,
        "policy": p_note, "policy_parameters": bench.parameter_count(policy),
        "dynamics": d_note, "dynamics_parameters": bench.parameter_count(dynamics),
        "state_size": task.layout.size, "obs_size": task.obs_size,
        "action_size": task.action_size,
    }
    return task, policy, dynamics, networks


def _default_policy(cfg: BenchPlannerConfig, task: Task, device: torch.device
                    ) -> tuple[Any, str]:
    # A policy plugin builds networks only by training (its contract has no `create`):
    # the benchmark times a stand-in shaped like the ppo plugin's default network.
    try:
        load_choice(cfg.policy, prefix="policy")
        why = f"the {cfg.policy.name} plugin cannot build an untrained network"
    except UserError as exc:
        why = str(exc)
    sizes = tuple(cfg.standin_policy_units)
    units = "-".join(map(str, sizes))
    return (bench.StandInPolicy(task.obs_size, task.action_size, sizes).to(device),
            f"stand-in: random-weight ELU trunk {units} + mean, log-std, value heads "
            f"(the ppo plugin's default sizes unless standin_policy_units is set); {why}")


def _default_dynamics(cfg: BenchPlannerConfig, task: Task, device: torch.device
                      ) -> tuple[Any, str]:
    try:
        _entry, factory, options = load_choice(cfg.dynamics, prefix="dynamics")
        model = factory.create(task.layout, task.action_size, options, device)
        return model, f"{cfg.dynamics.name} plugin default model (untrained)"
    except UserError as exc:
        sizes = tuple(cfg.standin_dynamics_units)
        units = "-".join(map(str, sizes))
        return (bench.StandInDynamics(task.layout, task.action_size, sizes).to(device),
                f"stand-in: random-weight ReLU MLP {units} predicting a delta; {exc}")


def decision_inputs(task: Task, envs: int, device: torch.device
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """One seeded batch of states and goals: what `benchmark planner` plans for."""
    gen = torch.Generator().manual_seed(0)
    state = torch.randn(envs, task.layout.size, generator=gen) * 0.1
    goal = torch.randn(envs, task.goal_size, generator=gen)
    if task.layout.has("object_quat"):
        q = task.layout.slice("object_quat")
        state[:, q] = torch.nn.functional.normalize(torch.randn(envs, 4, generator=gen), dim=1)
    if task.goal_size == 4:
        goal = torch.nn.functional.normalize(goal, dim=1)
    return state.to(device), goal.to(device)


def _measure(cfg: BenchPlannerConfig, task: Task, policy: Any, dynamics: Any, n: int, h: int,
             mode: str, device: torch.device) -> tuple[dict[str, Any], Any]:
    plan = LookaheadPlanner(task, policy, dynamics, horizon=h, trajectories=n,
                            elites=min(cfg.elites, n), gamma=PPO_GAMMA,
                            bootstrap=cfg.bootstrap, autocast=mode, device=device, seed=0)
    state, goal = decision_inputs(task, cfg.envs, device)
    details = plan.plan_details(state, goal)
    calls = bench.record_matmuls(lambda: plan.plan(state, goal))
    ms = bench.time_ms(lambda: plan.plan(state, goal), cfg.min_time_s)
    roofline = bench.time_ms(bench.replay(calls, device), cfg.min_time_s)
    gflop = sum(c.flops for c in calls) / 1e9
    row = {"trajectories": n, "horizon": h, "envs": cfg.envs, "autocast": mode,
           "ms_per_decision": ms, "roofline_ms": roofline, "ratio": ms / roofline,
           "gflop_per_decision": gflop, "gflops_achieved": gflop / (ms / 1e3),
           "matmuls_per_decision": len(calls)}
    return row, details


def _action_change(ref: Any, other: Any) -> dict[str, Any]:
    elites_ref = ref.elites.sort(dim=1).values
    elites_new = other.elites.sort(dim=1).values
    return {
        "action_max_abs_diff_vs_fp32": float((other.action - ref.action).abs().max()),
        "same_elites_as_fp32": bool(torch.equal(elites_ref, elites_new)),
        "returns_max_abs_diff_vs_fp32": float((other.returns - ref.returns).abs().max()),
    }


def _markdown(report: dict[str, Any]) -> str:
    nets = report["networks"]
    lines = [
        "# benchmark planner", "",
        f"{report['threads']} CPU thread(s), {report['envs']} env(s) per decision, "
        f"E={report['elites']}, bootstrap {report['bootstrap']}, torch {report['torch']} "
        f"({report['cpu_capability']}).", "",
        f"- task: {nets['task']}",
        f"- policy: {nets['policy']} ({nets['policy_parameters']} parameters)",
        f"- dynamics: {nets['dynamics']} ({nets['dynamics_parameters']} parameters)", "",
        "| N | H | precision | ms / decision | roofline ms | ratio | GFLOP | bf16 action "
        "change |", "|---|---|---|---|---|---|---|---|",
    ]
    for r in report["rows"]:
        change = r.get("action_max_abs_diff_vs_fp32")
        change_s = "-" if change is None else (
            f"{change:.3g} ({'same' if r['same_elites_as_fp32'] else 'other'} elites)")
        lines.append(
            f"| {r['trajectories']} | {r['horizon']} | {r['autocast']} | "
            f"{r['ms_per_decision']:.2f} | {r['roofline_ms']:.2f} | {r['ratio']:.2f} | "
            f"{r['gflop_per_decision']:.3f} | {change_s} |")
    return "\n".join(lines) + "\n"

