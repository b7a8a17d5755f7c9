"""The cells of ``generalize`` and ``benchmark cost``: plan-eval's evaluation, one cell.

Both functions run where the executor schedules them (this process, a pool worker, a
Ray task): they load the artifacts named in the cell's config, build the simulator from
its fully resolved options, and evaluate through :mod:`lookahead_cli.evaluation`, so a
cell's rows have exactly plan-eval's fields. A cell config holds only plain data and
absolute paths; see :func:`lookahead_cli.sweeps.plan.base_cell_config` for its fields.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import torch

from .. import checks
from ..artifacts import load_dynamics_run, load_policy_run
from ..config import PlannerChoice, SimulatorChoice
from ..errors import UserError
from ..evaluation import (
    PlannerController,
    PolicyController,
    evaluate,
    paired_gain,
    seconds_per_step,
    summarize,
)
from ..runs import resolve_device, seed_everything
from .sources import resolve_choice


@functools.lru_cache(maxsize=8)
def _policy_run(path: str, digest: str | None, device: str) -> Any:
    """A policy run loaded once per worker process (``digest`` keys a changed file)."""
    return load_policy_run(Path(path), torch.device(device))


@functools.lru_cache(maxsize=8)
def _dynamics_run(path: str, digest: str | None, device: str) -> Any:
    """A dynamics run loaded once per worker process."""
    return load_dynamics_run(Path(path), torch.device(device))


def _context(factory: Any, options: Any) -> dict[str, Any]:
    described = factory.describe(options)
    return {"object": described.get("object"), "actuation": described.get("actuation")}


def _controllers(config: dict[str, Any], methods: list[str], device: Any) -> tuple:
    """The simulator (factory, options, task) and the controllers a cell asks for."""
    from ..planning.plugin import check_compatible

    sim_factory, sim_opts = resolve_choice(SimulatorChoice.model_validate(config["sim"]), "sim")
    task = sim_factory.make_task(sim_opts)
    prun = _policy_run(config["policy_run"], config.get("policy_sha256"), str(device))
    controllers = []
    for method in methods:
        if method == "ppo":
            controllers.append(PolicyController(task, prun.policy,
                                                config.get("ppo_deterministic", True), "ppo"))
        elif method == "ppo-mpc":
            drun = _dynamics_run(config["dynamics_run"], config.get("dynamics_sha256"),
                                 str(device))
            check_compatible(task, prun.policy, drun.model)
            planner_factory, planner_opts = resolve_choice(
                PlannerChoice.model_validate(config["planner"]), "planner")
            planner = planner_factory.create(planner_opts, task, prun.policy, drun.model,
                                             device, int(config["seed"]))
            controllers.append(PlannerController(planner, "ppo-mpc"))
        else:
            raise UserError(f"unknown method {method!r}; expected ppo or ppo-mpc")
    return sim_factory, sim_opts, controllers


def evaluate_methods(config: dict[str, Any]) -> dict[str, Any]:
    """Evaluate each method of ``config["methods"]`` on the same seeds; one cell's result.

    Config keys: ``sim`` and ``planner`` (choices with full options), ``policy_run``,
    ``dynamics_run`` (absolute paths), ``methods`` (``["ppo", "ppo-mpc"]`` or one of
    them), ``episodes``, ``num_envs``, ``seed``, ``device``, ``ppo_deterministic``,
    ``timing_steps`` (0: seconds per step not measured).

    Returns:
        ``{"rows": [...], "episodes": {method: [episode dicts]}, "gain": ...}``: one
        plan-eval row per method (``summarize``), every episode (for paired gains
        across cells) and, when both methods ran, PPO-MPC's paired gain over PPO.
    """
    device = resolve_device(config.get("device", "cpu"))
    seed = int(config["seed"])
    seed_everything(seed)
    sim_factory, sim_opts, controllers = _controllers(config, list(config["methods"]), device)
    context = _context(sim_factory, sim_opts)
    results: dict[str, list] = {}
    with checks.make_env(sim_factory, sim_opts, int(config["num_envs"]), seed) as env:
        max_steps = int(env.max_episode_steps)
        for ctrl in controllers:
            results[ctrl.name] = evaluate(env, ctrl, int(config["episodes"]), seed, device)
    timing: dict[str, tuple[float | None, float | None]] = {}
    steps = int(config.get("timing_steps", 0))
    if steps > 0:
        with checks.make_env(sim_factory, sim_opts, 1, seed) as one:
            for ctrl in controllers:
                timing[ctrl.name] = seconds_per_step(one, ctrl, steps, seed, device)
    rows = []
    for ctrl in controllers:
        sps, act = timing.get(ctrl.name, (None, None))
        rows.append(summarize(results[ctrl.name], method=ctrl.name, max_episode_steps=max_steps,
                              seconds_per_step=sps, controller_seconds_per_step=act,
                              **context))
    out: dict[str, Any] = {
        "rows": rows,
        "episodes": {name: [s.to_dict() for s in stats] for name, stats in results.items()},
        "max_episode_steps": max_steps,
    }
    if "ppo" in results and "ppo-mpc" in results:
        out["gain"] = paired_gain(results["ppo"], results["ppo-mpc"])
    return out
