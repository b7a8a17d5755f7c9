"""Bar plot of an evaluation table (PPO against PPO-MPC, or any set of rows)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import save_figure

#: Panels: (row key, title). Average reward carries its 95% interval as error bars.
PANELS = (
    ("average_reward", "Average reward (95% CI)"),
    ("consecutive_successes", "Consecutive successes"),
    ("episode_length", "Episode length (steps)"),
    ("runtime_per_success_s", "Runtime per success (s)"),
)


def _value(row: dict[str, Any], key: str) -> float:
    value = row.get(key)
    if isinstance(value, dict):
        value = value.get("mean")
    return float("nan") if value is None else float(value)


def plot_evaluation(
    rows: Sequence[dict[str, Any]], path: Path, title: str = "",
    label_keys: Sequence[str] = ("method",),
) -> Path:
    """Write a PNG with one bar panel per metric, one bar per row.

    Args:
        rows: rows from :func:`lookahead_cli.evaluation.summarize`.
        path: the PNG to write (atomically).
        title: figure title.
        label_keys: row keys joined for each bar's label.

    Returns:
        ``path``.
    """
    import matplotlib.pyplot as plt

    labels = [" ".join(str(r.get(k)) for k in label_keys if r.get(k) is not None) for r in rows]
    colors = [f"C{i % 10}" for i in range(len(rows))]
    fig, axes = plt.subplots(1, len(PANELS), figsize=(3.2 * len(PANELS), 3.4))
    for ax, (key, panel_title) in zip(axes, PANELS):
        values = [_value(r, key) for r in rows]
        yerr = None
        if key == "average_reward":
            lows, highs = [], []
            for r, v in zip(rows, values):
                lo, hi = r[key]["ci95"]
                lows.append(0.0 if lo is None else v - lo)
                highs.append(0.0 if hi is None else hi - v)
            yerr = [lows, highs]
        heights = [0.0 if v != v else v for v in values]  # NaN: undefined, drawn as n/a
        ax.bar(range(len(rows)), heights, color=colors, yerr=yerr, capsize=4)
        ax.set_xlim(-0.5, len(rows) - 0.5)
        ax.set_xticks(range(len(rows)), labels, rotation=20, ha="right")
        ax.set_title(panel_title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        for i, v in enumerate(values):
            if v != v:  # no success, or runtime not measured
                ax.text(i, 0, "n/a", ha="center", va="bottom", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
