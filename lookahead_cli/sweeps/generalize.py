"""``generalize``: the paper's density, size and cross-object tables as a sweep.

One cell per swept value. Each cell runs PPO and PPO-MPC on the same seeds with the
policy and the dynamics model trained on the nominal object (density and size sweeps),
or with the policy of ``--policy-object`` guided by the dynamics model of each
evaluated object (cross-object guiding).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from pydantic import Field, field_validator

from ..errors import UserError
from ..runs import RunDir, atomic_write_text
from .cells import Cell
from .grid import parse_grid
from .runner import SweepOutcome
from .sources import EvalSweepConfig, Sources
from .tables import long_csv, paper_table_csv, paper_table_markdown, rows_of


class GeneralizeConfig(EvalSweepConfig):
    """Config of ``generalize``."""

    density: Optional[list[float]] = Field(
        None, description="Density multipliers (sim.options.density), a grid such as "
        "0.5..32 (the paper's 0.5, 1, 2, ..., 32).")
    size: Optional[list[float]] = Field(
        None, description="Size multipliers (sim.options.size), a grid such as 0.8..1.2:5.")

    @field_validator("density", "size", mode="before")
    @classmethod
    def _grid(cls, value: Any, info: Any) -> Any:
        if isinstance(value, str | int | float):
            return parse_grid(str(value), flag=info.field_name, positive=True)
        return value

    @field_validator("density", "size")
    @classmethod
    def _positive(cls, value: list[float] | None, info: Any) -> list[float] | None:
        for v in value or []:
            if v <= 0:
                raise ValueError(f"{info.field_name} multipliers must be greater than 0")
        return value


@dataclass
class GeneralizePlan:
    """The grid of a generalize run.

    Attributes:
        swept: ``density``, ``size`` or ``object``.
        values: the swept values in order.
        cells: one cell per value.
        policy_objects: the object each cell's policy was trained on (``None``: unknown).
    """

    swept: str
    values: list[Any]
    cells: list[Cell]
    policy_objects: list[Any]


def swept_dimension(cfg: GeneralizeConfig, objects: list[str]) -> str:
    """Which value the rows are: exactly one of density, size or object.

    Raises:
        UserError: two sweeps at once, or none.
    """
    given = [name for name in ("density", "size") if getattr(cfg, name)]
    if len(given) == 2:
        raise UserError("give one sweep at a time: --density or --size, not both")
    if given:
        if len(objects) > 1:
            raise UserError(f"--{given[0]} sweeps one object; got --object "
                            f"{','.join(objects)}")
        return given[0]
    if len(objects) > 1 or cfg.policy_object is not None:
        return "object"
    raise UserError("nothing to sweep: give --density GRID, --size GRID, or --object A,B "
                    "(with --policy-object P for cross-object guiding)")


def plan(cfg: GeneralizeConfig, sources: Sources) -> GeneralizePlan:
    """The cells of ``cfg``'s sweep, each checked (artifacts, options, sizes).

    Raises:
        UserError: see :func:`swept_dimension` and :meth:`Sources.cell_config`.
    """
    objects = sources.objects
    swept = swept_dimension(cfg, objects)
    values: list[Any] = list(getattr(cfg, swept)) if swept != "object" else list(objects)
    cells, policy_objects = [], []
    for value in values:
        obj = value if swept == "object" else objects[0]
        overrides = {} if swept == "object" else {swept: float(value)}
        config = sources.cell_config(obj, ["ppo", "ppo-mpc"], overrides)
        config["kind"] = "generalize"
        trained = sources.policy(Path(config["policy_run"])).sim.options.get("object")
        policy_objects.append(trained)
        cells.append(Cell({swept: value}, config))
    return GeneralizePlan(swept, values, cells, policy_objects)


def report(gplan: GeneralizePlan, outcome: SweepOutcome, run: RunDir, cfg: GeneralizeConfig,
           sources: Sources) -> tuple[dict[str, Any], str]:
    """Write results.csv, table.csv and generalize.png; return the report and Markdown."""
    from ..plots.sweeps import plot_sweep

    extra = [{"policy_object": p} for p in gplan.policy_objects]
    rows = rows_of(gplan.swept, gplan.values, gplan.cells, outcome, extra)
    gains = []
    for value, cell in zip(gplan.values, gplan.cells):
        record = outcome.records.get(cell.id)
        if record is not None and "gain" in record["result"]:
            gains.append({gplan.swept: value, **record["result"]["gain"]})
    atomic_write_text(run.file("results.csv"), long_csv(gplan.swept, rows))
    atomic_write_text(run.file("table.csv"), paper_table_csv(gplan.swept, gplan.values, rows))
    obj = sources.objects[0] if gplan.swept != "object" else None
    title = _title(gplan, obj, sources.actuation)
    plot_sweep(rows, gplan.swept, gplan.values, run.file("generalize.png"), title=title)
    first = gplan.cells[0].config
    settings = {
        "swept": gplan.swept, "values": gplan.values, "object": obj,
        "actuation": sources.actuation, "episodes": cfg.episodes, "num_envs": cfg.num_envs,
        "seed": cfg.seed, "planner": first.get("planner"),
        "policy_runs": sorted({c.config["policy_run"] for c in gplan.cells}),
        "dynamics_runs": sorted({c.config["dynamics_run"] for c in gplan.cells}),
    }
    summary = outcome.summary(len(gplan.cells))
    files = ["report.md", "results.csv", "table.csv", "generalize.png", "cells/"]
    rep = {"sweep": gplan.swept, "rows": rows, "gains": gains, "settings": settings,
           "cells": summary, "files": files}
    markdown = "\n".join([
        f"# generalize: {title}", "",
        _settings_line(settings, first), "",
        paper_table_markdown(gplan.swept, gplan.values, rows, gains, outcome, gplan.cells),
        _cells_line(summary), "",
        "Average reward: per-step reward averaged over an episode, mean ± half-width of "
        "the 95% Student-t interval over episodes; both methods play the same starts. "
        "Gain: PPO-MPC minus PPO average reward, paired by episode.",
    ]) + "\n"
    return rep, markdown


def _title(gplan: GeneralizePlan, obj: str | None, actuation: str | None) -> str:
    if gplan.swept == "object":
        trained = sorted({str(p) for p in gplan.policy_objects if p is not None})
        policy = f"policy trained on {', '.join(trained)}" if trained else "policy"
        return f"{policy}, guided by each object's model" + (f" ({actuation})"
                                                             if actuation else "")
    return f"{gplan.swept} multipliers on the {obj}" + (f" ({actuation})" if actuation
                                                        else "")


def _settings_line(settings: dict[str, Any], first: dict[str, Any]) -> str:
    popts = (first.get("planner") or {}).get("options", {})
    return (f"H={popts.get('horizon')}, N={popts.get('trajectories')}, "
            f"E={popts.get('elites')}; {settings['episodes']} episodes per method and value on "
            f"the same starts (seed {settings['seed']}).")


def _cells_line(summary: dict[str, Any]) -> str:
    text = (f"Cells: {summary['finished']} of {summary['cells']} finished "
            f"({summary['skipped']} skipped as already finished, {summary['ran']} run).")
    if summary["failed"]:
        text += " Failed: " + "; ".join(
            f"{f['params']} after {f['attempts']} attempt(s): {f['error']}"
            for f in summary["failed"]) + "."
    return text
