"""The one evaluation path: PPO and PPO-MPC on the same starts, one cell.

``plan-eval`` is one cell evaluated in this process (with a progress bar and, if asked,
a video); ``generalize`` and ``benchmark cost`` are many cells, each run where the
executor schedules it (this process, a pool worker, a Ray task). A cell loads the
artifacts named in its config, builds the simulator from its fully resolved options and
evaluates through :mod:`lookahead_cli.evaluation`, so every row has the same fields. A
cell config holds only plain data and absolute paths; see
:meth:`lookahead_cli.sweeps.sources.Sources.cell_config` for its fields.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import torch

from .. import checks, layouts
from ..artifacts import load_dynamics_run, load_policy_run
from ..config import PlannerChoice, SimulatorChoice
from ..contracts import Discounted
from ..errors import UserError
from ..evaluation import (
    PlannerController,
    PolicyController,
    evaluate,
    paired_gain,
    record_episode,
    seconds_per_step,
    side_by_side,
    summarize,
)
from ..planning.build import build_planner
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


class EvalProgress(Protocol):
    """What a driver shows while one cell runs in its process (plan-eval's bar)."""

    def episode_callback(self, name: str) -> Callable[[Any], None]:
        """Called once per method; the callable is called after each episode."""

    def phase(self, text: str) -> None:
        """A new phase begins (timing, video)."""


def _controllers(config: dict[str, Any], methods: list[str], device: Any) -> tuple:
    """The simulator (factory, options, task) and the controllers a cell asks for."""
    sim_factory, sim_opts = resolve_choice(SimulatorChoice.model_validate(config["sim"]), "sim")
    task = sim_factory.make_task(sim_opts)
    prun = _policy_run(config["policy_run"], config.get("policy_sha256"), str(device))
    layouts.require_runs_match(task, str(config["sim"]["name"]), prun)
    controllers, gamma = [], None
    for method in methods:
        if method == "ppo":
            controllers.append(PolicyController(task, prun.policy,
                                                config.get("ppo_deterministic", True), "ppo"))
        elif method == "ppo-mpc":
            drun = _dynamics_run(config["dynamics_run"], config.get("dynamics_sha256"),
                                 str(device))
            planner = build_planner(PlannerChoice.model_validate(config["planner"]), task,
                                    str(config["sim"]["name"]), prun.policy, drun, device,
                                    int(config["seed"]))
            controllers.append(PlannerController(planner, "ppo-mpc"))
            gamma = float(planner.gamma) if isinstance(planner, Discounted) else None
        else:
            raise UserError(f"unknown method {method!r}; expected ppo or ppo-mpc")
    return sim_factory, sim_opts, controllers, gamma


def evaluate_methods(config: dict[str, Any], progress: EvalProgress | None = None
                     ) -> dict[str, Any]:
    """Evaluate each method of ``config["methods"]`` on the same seeds; one cell's result.

    Config keys: ``sim`` and ``planner`` (choices with full options), ``policy_run``,
    ``dynamics_run`` (absolute paths), ``methods`` (``["ppo", "ppo-mpc"]`` or one of
    them), ``episodes``, ``num_envs``, ``seed``, ``device``, ``ppo_deterministic``,
    ``timing_steps`` (0: seconds per step not measured) and, optionally, ``video``
    (``{"path", "width", "height", "stride"}``: one episode of each method from the same
    start, side by side, as a GIF).

    Args:
        config: the cell's config.
        progress: shows the episodes and phases (``None``: quiet, as in a pool worker).

    Returns:
        ``{"rows": [...], "episodes": {method: [episode dicts]}, "gain": ...,
        "max_episode_steps": ..., "gamma_used": ...}``: one plan-eval row per method
        (``summarize``), every episode (for paired gains across cells), when both
        methods ran PPO-MPC's paired gain over PPO, and the planner's discount.
    """
    device = resolve_device(config.get("device", "cpu"))
    seed = int(config["seed"])
    seed_everything(seed)
    sim_factory, sim_opts, controllers, gamma = _controllers(config, list(config["methods"]),
                                                             device)
    context = _context(sim_factory, sim_opts)
    results: dict[str, list] = {}
    with checks.make_env(sim_factory, sim_opts, int(config["num_envs"]), seed) as env:
        max_steps = int(env.max_episode_steps)
        for ctrl in controllers:
            on_episode = progress.episode_callback(ctrl.name) if progress else None
            results[ctrl.name] = evaluate(env, ctrl, int(config["episodes"]), seed, device,
                                          on_episode=on_episode)
    timing: dict[str, tuple[float | None, float | None]] = {}
    steps = int(config.get("timing_steps", 0))
    video = config.get("video")
    if steps > 0 or video:
        with checks.make_env(sim_factory, sim_opts, 1, seed) as one:
            if steps > 0:
                for ctrl in controllers:
                    if progress:
                        progress.phase(f"timing {ctrl.name} (1 env)")
                    timing[ctrl.name] = seconds_per_step(one, ctrl, steps, seed, device)
            if video:
                if progress:
                    progress.phase("recording video")
                _record(one, controllers, seed, device, video)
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
        "gamma_used": gamma,
    }
    if "ppo" in results and "ppo-mpc" in results:
        out["gain"] = paired_gain(results["ppo"], results["ppo-mpc"])
    return out


def _record(env: Any, controllers: list, seed: int, device: Any,
            video: dict[str, Any]) -> None:
    """One episode per controller from the same start, side by side, as a GIF."""
    from ..video import write_video

    stride = int(video["stride"])
    clips = [record_episode(env, c, seed, device, int(video["width"]), int(video["height"]),
                            stride) for c in controllers]
    fps = max(1, round(1.0 / (env.control_dt * stride)))
    write_video(side_by_side(*clips), Path(video["path"]), fps)
