"""``benchmark cost``: the paper's computational-cost study over a grid of (H, N, E).

Per object, one PPO cell and one PPO-MPC cell per (H, N, E), all on the same seeds:
each evaluates episodes (reward, successes) and times control steps with one
environment (seconds per step, controller and simulator together, as the paper's
iterations per second). The report adds, per PPO-MPC setting, its paired reward gain
over PPO and whether it is on the Pareto front of gain against seconds per step.
Timings are printed, never asserted; run cells one at a time (the default,
``--workers 1``) so that they do not share CPUs with each other.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

from pydantic import Field, field_validator

from ..errors import UserError
from ..evaluation import EpisodeResult, paired_gain
from ..metrics import format_mean_ci
from ..runs import RunDir, atomic_write_text
from .cells import Cell
from .grid import parse_grid
from .options import SweepOptions
from .runner import SweepOutcome
from .sources import EvalSweepConfig, Sources
from .tables import long_csv, pareto_front

GRID_KEYS = ("horizon", "trajectories", "elites")


class CostConfig(EvalSweepConfig):
    """Config of ``benchmark cost``."""

    horizon: list[int] = Field([1, 2, 5], description="H values (grid syntax on the "
                               "command line); paper setting 2.")
    trajectories: list[int] = Field([256, 1024], description="N values; paper setting 1024.")
    elites: list[int] = Field([2], description="E values; paper setting 2. Settings with "
                              "E > N are left out.")
    timing_steps: int = Field(50, ge=1, description="Control steps timed per cell with one "
                              "environment (after 3 untimed ones).")
    sweep: SweepOptions = Field(
        default_factory=lambda: SweepOptions(workers=1, torch_threads=1),
        description="Executor (default: one cell at a time on one torch thread, so that "
        "timings do not compete for CPUs).")

    @field_validator("horizon", "trajectories", "elites", mode="before")
    @classmethod
    def _grid(cls, value: Any, info: Any) -> Any:
        if isinstance(value, str | int):
            return parse_grid(str(value), flag=info.field_name, integer=True, positive=True)
        return value

    @field_validator("horizon", "trajectories", "elites")
    @classmethod
    def _positive(cls, value: list[int], info: Any) -> list[int]:
        if not value:
            raise ValueError(f"{info.field_name} needs at least one value")
        for v in value:
            if v < 1:
                raise ValueError(f"{info.field_name} values must be at least 1")
        return value


@dataclass
class CostPlan:
    """The cells of a cost run: per object a PPO cell, then the PPO-MPC settings."""

    cells: list[Cell]
    settings: list[tuple[int, int, int]]
    left_out: list[tuple[int, int, int]]


def plan(cfg: CostConfig, sources: Sources) -> CostPlan:
    """One PPO cell and one PPO-MPC cell per valid (H, N, E), for each object.

    Raises:
        UserError: no valid setting, or what :meth:`Sources.cell_config` raises.
    """
    combos = list(itertools.product(cfg.horizon, cfg.trajectories, cfg.elites))
    settings = [c for c in combos if c[2] <= c[1]]
    left_out = [c for c in combos if c[2] > c[1]]
    if not settings:
        raise UserError("every (H, N, E) in the grid has E > N; give elites at most "
                        "trajectories")
    cells = []
    for obj in sources.objects:
        ppo = sources.cell_config(obj, ["ppo"], {})
        cells.append(Cell({"object": obj, "method": "ppo"}, {"kind": "cost", **ppo}))
        for h, n, e in settings:
            config = sources.cell_config(obj, ["ppo-mpc"], {}, {"horizon": h,
                                                                "trajectories": n,
                                                                "elites": e})
            cells.append(Cell({"object": obj, "method": "ppo-mpc", "horizon": h,
                               "trajectories": n, "elites": e}, {"kind": "cost", **config}))
    return CostPlan(cells, settings, left_out)


def _stats(record: dict[str, Any], method: str) -> list[EpisodeResult]:
    return [EpisodeResult.from_dict(e) for e in record["result"]["episodes"][method]]


def cost_rows(cplan: CostPlan, outcome: SweepOutcome) -> list[dict[str, Any]]:
    """One row per finished cell: plan-eval's fields, the (H, N, E), iterations per
    second, cost relative to PPO, the paired reward gain over PPO and the Pareto flag."""
    rows: list[dict[str, Any]] = []
    by_object: dict[Any, list[dict[str, Any]]] = {}
    ppo_stats: dict[Any, list[EpisodeResult]] = {}
    ppo_sps: dict[Any, float | None] = {}
    for cell in cplan.cells:
        record = outcome.records.get(cell.id)
        if record is None or cell.params["method"] != "ppo":
            continue
        ppo_stats[cell.params["object"]] = _stats(record, "ppo")
        ppo_sps[cell.params["object"]] = record["result"]["rows"][0].get("seconds_per_step")
    for cell in cplan.cells:
        record = outcome.records.get(cell.id)
        if record is None:
            continue
        obj, method = cell.params["object"], cell.params["method"]
        row = dict(record["result"]["rows"][0])
        sps = row.get("seconds_per_step")
        out = {"object": obj, "method": method,
               **{k: cell.params.get(k) for k in GRID_KEYS}, **row}
        out["object"] = row.get("object", obj)
        out["iterations_per_second"] = 1.0 / sps if sps else None
        base = ppo_sps.get(obj)
        out["cost_ratio"] = sps / base if sps and base else None
        out["reward_gain"], out["reward_gain_pct"], out["pareto"] = None, None, None
        if method == "ppo-mpc" and obj in ppo_stats:
            gain = paired_gain(ppo_stats[obj], _stats(record, "ppo-mpc"))
            out["reward_gain"] = gain["average_reward_difference"]
            out["reward_gain_pct"] = gain["average_reward_gain_pct"]
        rows.append(out)
        by_object.setdefault(obj, []).append(out)
    for obj_rows in by_object.values():
        mpc = [r for r in obj_rows if r["method"] == "ppo-mpc"]
        flags = pareto_front([(r.get("seconds_per_step"),
                               (r["reward_gain"] or {}).get("mean")) for r in mpc])
        for r, flag in zip(mpc, flags):
            r["pareto"] = flag
    return rows


COST_COLUMNS = ("object", "method", "horizon", "trajectories", "elites", "seconds_per_step",
                "iterations_per_second", "controller_seconds_per_step", "cost_ratio",
                "timesteps_per_success", "runtime_per_success_s", "reward_gain_mean",
                "reward_gain_ci95_low", "reward_gain_ci95_high", "reward_gain_pct", "pareto")


def _n(value: Any, digits: int, none: str = "-") -> str:
    return none if value is None else f"{value:.{digits}f}"


def cost_markdown(rows: list[dict[str, Any]]) -> str:
    """The cost table in Markdown (timesteps per success ``inf`` when no goal was met)."""
    head = ["Object", "Method", "H", "N", "E", "s / step", "it / s", "controller ms / step",
            "x PPO cost", "Timesteps / Success", "Runtime / Success (s)", "Average Reward",
            "Gain over PPO", "Pareto"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        ctrl = r.get("controller_seconds_per_step")
        gain = r.get("reward_gain")
        gain_text = "-" if gain is None else format_mean_ci(gain)
        if gain is not None and r.get("reward_gain_pct") is not None:
            gain_text += f" ({r['reward_gain_pct']:+.1f}%)"
        tps = r.get("timesteps_per_success")
        cells = [str(r.get("object")), "PPO-MPC" if r["method"] == "ppo-mpc" else "PPO",
                 *("-" if r.get(k) is None else str(r[k]) for k in GRID_KEYS),
                 _n(r.get("seconds_per_step"), 4), _n(r.get("iterations_per_second"), 1),
                 _n(None if ctrl is None else 1000.0 * ctrl, 2), _n(r.get("cost_ratio"), 2),
                 "inf" if tps is None else f"{tps:.3f}",
                 _n(r.get("runtime_per_success_s"), 3, none="inf"),
                 format_mean_ci(r["average_reward"]), gain_text,
                 {True: "yes", False: "", None: ""}[r.get("pareto")]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def cost_csv(rows: list[dict[str, Any]]) -> str:
    flat = []
    for r in rows:
        f = dict(r)
        gain = r.get("reward_gain") or {}
        f["reward_gain_mean"] = gain.get("mean")
        f["reward_gain_ci95_low"], f["reward_gain_ci95_high"] = gain.get("ci95", [None, None])
        flat.append(f)
    return long_csv(list(COST_COLUMNS[:5]), flat, extra=COST_COLUMNS[5:])


def report(cplan: CostPlan, outcome: SweepOutcome, run: RunDir, cfg: CostConfig,
           sources: Sources) -> tuple[dict[str, Any], str]:
    """Write results.csv and cost.png; return the report and its Markdown."""
    from ..plots.sweeps import plot_pareto

    rows = cost_rows(cplan, outcome)
    atomic_write_text(run.file("results.csv"), cost_csv(rows))
    objects = sources.objects
    where = ", ".join(str(o) for o in objects if o is not None) or sources.sim_name
    title = f"PPO-MPC cost on {where}" + (f" ({sources.actuation})" if sources.actuation
                                          else "")
    plot_pareto(rows, run.file("cost.png"), title=title)
    summary = outcome.summary(len(cplan.cells))
    settings = {"objects": objects, "actuation": sources.actuation, "grid": {
        "horizon": cfg.horizon, "trajectories": cfg.trajectories, "elites": cfg.elites},
        "left_out": [list(c) for c in cplan.left_out], "episodes": cfg.episodes,
        "num_envs": cfg.num_envs, "timing_steps": cfg.timing_steps, "seed": cfg.seed,
        "workers": cfg.sweep.workers, "executor": cfg.sweep.executor}
    rep = {"rows": rows, "settings": settings, "cells": summary,
           "files": ["report.md", "results.csv", "cost.png", "cells/"]}
    note = ""
    if cplan.left_out:
        note = ("Left out (E > N): " + ", ".join(f"H{h} N{n} E{e}" for h, n, e in cplan.left_out)
                + ".\n\n")
    failed = "".join(f"\nFailed: {f['params']}: {f['error']}" for f in summary["failed"])
    markdown = (
        f"# benchmark cost: {title}\n\n"
        f"{cfg.episodes} episodes per cell on the same starts (seed {cfg.seed}); seconds per "
        f"step timed over {cfg.timing_steps} control steps with one environment (controller "
        "plus simulator); it / s = 1 / (s / step). Gain: PPO-MPC minus PPO average reward, "
        "paired by episode. Pareto: no other setting has a gain at least as high for a cost "
        "at most as low.\n\n" + cost_markdown(rows) + "\n" + note
        + f"Cells: {summary['finished']} of {summary['cells']} finished "
        f"({summary['skipped']} skipped, {summary['ran']} run).{failed}\n")
    return rep, markdown
