"""Tables of sweep results: the rows, the paper's wide table, CSV, and the Pareto front."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from typing import Any

from ..metrics import CSV_COLUMNS, format_mean_ci
from .cells import Cell
from .runner import SweepOutcome

#: Headers of the swept values.
SWEPT_HEADERS = {"density": "Density multiplier", "size": "Size multiplier",
                 "object": "Object"}

#: The paper's columns: (header, row key); each shown for PPO-MPC, then PPO.
PAPER_COLUMNS = (("Average Reward", "average_reward"),
                 ("Consecutive Successes", "consecutive_successes"),
                 ("Episode Length", "episode_length"))

METHODS = ("ppo-mpc", "ppo")
METHOD_NAMES = {"ppo-mpc": "PPO-MPC", "ppo": "PPO"}


def show_value(value: Any) -> str:
    """A swept value as tables show it (``0.5``, ``32``, ``egg``)."""
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def rows_of(swept: str, values: Sequence[Any], cells: Sequence[Cell], outcome: SweepOutcome,
            extra: Sequence[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Every finished cell's plan-eval rows, each led by its swept value (grid order)."""
    rows = []
    for i, (value, cell) in enumerate(zip(values, cells)):
        record = outcome.records.get(cell.id)
        if record is None:
            continue
        for row in record["result"]["rows"]:
            rows.append({swept: value, **row, **(extra[i] if extra else {})})
    return rows


def _find(rows: Sequence[dict[str, Any]], swept: str, value: Any, method: str) -> dict | None:
    for row in rows:
        if row.get(swept) == value and row.get("method") == method:
            return row
    return None


def _num(value: Any, digits: int) -> str:
    if value is None:
        return "inf"
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return f"{value:.{digits}f}"


def _cell_text(row: dict[str, Any] | None, key: str) -> str:
    if row is None:
        return "-"
    if key == "average_reward":
        return format_mean_ci(row[key])
    return _num(row.get(key), 1)


def _gain_text(gain: dict[str, Any] | None) -> str:
    if gain is None:
        return "-"
    diff = gain["average_reward_difference"]
    text = format_mean_ci(diff)
    pct = gain.get("average_reward_gain_pct")
    return f"{text} ({pct:+.1f}%)" if pct is not None else text


def paper_table_markdown(swept: str, values: Sequence[Any], rows: Sequence[dict[str, Any]],
                         gains: Sequence[dict[str, Any]], outcome: SweepOutcome,
                         cells: Sequence[Cell]) -> str:
    """The paper's generalization table: one row per value, each metric for both methods."""
    head = [SWEPT_HEADERS.get(swept, swept)]
    for title, _key in PAPER_COLUMNS:
        head += [f"{title} {METHOD_NAMES[m]}" for m in METHODS]
    head.append("Gain (paired)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    failed = {c.id: f for c, f in outcome.failed}
    by_value = {g[swept]: g for g in gains}
    for value, cell in zip(values, cells):
        cells_text = [show_value(value)]
        if cell.id not in outcome.records:
            why = failed.get(cell.id, {}).get("error", "not run")
            cells_text += [f"failed: {why}" if cell.id in failed else "not run"]
            cells_text += [""] * (len(head) - 2)
        else:
            for _title, key in PAPER_COLUMNS:
                cells_text += [_cell_text(_find(rows, swept, value, m), key) for m in METHODS]
            cells_text.append(_gain_text(by_value.get(value)))
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells_text) + " |")
    return "\n".join(lines) + "\n"


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    flat = dict(row)
    reward = row.get("average_reward") or {}
    flat["average_reward_mean"] = reward.get("mean")
    lo, hi = reward.get("ci95", [None, None])
    flat["average_reward_ci95_low"], flat["average_reward_ci95_high"] = lo, hi
    return flat


def _csv(columns: Sequence[str], rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore",
                            lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})
    return buf.getvalue()


def long_csv(swept: str | Sequence[str], rows: Sequence[dict[str, Any]],
             extra: Sequence[str] = ()) -> str:
    """One CSV line per (value, method): the swept value(s), then plan-eval's columns."""
    lead = [swept] if isinstance(swept, str) else list(swept)
    columns = lead + [c for c in CSV_COLUMNS if c not in lead]
    columns += [c for c in extra if c not in columns]
    return _csv(columns, [_flat(r) for r in rows])


def paper_table_csv(swept: str, values: Sequence[Any], rows: Sequence[dict[str, Any]]) -> str:
    """The paper's wide table as CSV: one line per value, each metric for both methods."""
    columns = [swept]
    for _title, key in PAPER_COLUMNS:
        for m in METHODS:
            columns += ([f"{key}_mean_{m}", f"{key}_ci95_low_{m}", f"{key}_ci95_high_{m}"]
                        if key == "average_reward" else [f"{key}_{m}"])
    lines = []
    for value in values:
        line: dict[str, Any] = {swept: value}
        for m in METHODS:
            row = _find(rows, swept, value, m)
            if row is None:
                continue
            flat = _flat(row)
            line[f"average_reward_mean_{m}"] = flat["average_reward_mean"]
            line[f"average_reward_ci95_low_{m}"] = flat["average_reward_ci95_low"]
            line[f"average_reward_ci95_high_{m}"] = flat["average_reward_ci95_high"]
            line[f"consecutive_successes_{m}"] = row.get("consecutive_successes")
            line[f"episode_length_{m}"] = row.get("episode_length")
        lines.append(line)
    return _csv(columns, lines)


def pareto_front(points: Sequence[tuple[float, float]]) -> list[bool]:
    """Which points no other point beats: cost (x) no higher *and* gain (y) no lower,
    one of them strictly. Points with an undefined value are never on the front.

    Args:
        points: ``(cost, gain)`` pairs.

    Returns:
        One flag per point.
    """
    def ok(p: tuple[float, float]) -> bool:
        return all(v is not None and math.isfinite(v) for v in p)

    flags = []
    for i, (ci, gi) in enumerate(points):
        if not ok((ci, gi)):
            flags.append(False)
            continue
        dominated = any(
            ok((cj, gj)) and cj <= ci and gj >= gi and (cj < ci or gj > gi)
            for j, (cj, gj) in enumerate(points) if j != i
        )
        flags.append(not dominated)
    return flags
