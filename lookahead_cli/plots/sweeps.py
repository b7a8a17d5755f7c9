"""Plots of sweeps: reward against the swept value, and reward gain against cost."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import save_figure

#: Line colour and label of each method.
STYLE = {"ppo-mpc": ("C1", "PPO-MPC"), "ppo": ("C0", "PPO")}


def _reward(row: dict[str, Any]) -> tuple[float, float, float]:
    cell = row["average_reward"]
    mean = float(cell["mean"])
    lo, hi = cell["ci95"]
    return mean, mean if lo is None else float(lo), mean if hi is None else float(hi)


def plot_sweep(rows: Sequence[dict[str, Any]], swept: str, values: Sequence[Any], path: Path,
               title: str = "") -> Path:
    """Average reward with its 95% band against the swept value, for both methods.

    Density multipliers go on a log2 axis (the paper's grid doubles); objects are
    categories (error bars instead of bands). Values whose cell did not finish leave a
    gap.

    Args:
        rows: sweep rows (each with ``swept``, ``method`` and ``average_reward``).
        swept: ``density``, ``size`` or ``object``.
        values: the swept values in grid order.
        path: the PNG to write (atomically).
        title: figure title.

    Returns:
        ``path``.
    """
    import matplotlib.pyplot as plt

    categorical = swept == "object"
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    positions = {v: (i if categorical else float(v)) for i, v in enumerate(values)}
    for k, (method, (color, label)) in enumerate(STYLE.items()):
        xs, means, lows, highs = [], [], [], []
        for value in values:
            row = next((r for r in rows if r.get(swept) == value and r["method"] == method),
                       None)
            if row is None:
                xs.append(positions[value])
                means.append(float("nan"))
                lows.append(float("nan"))
                highs.append(float("nan"))
                continue
            mean, lo, hi = _reward(row)
            xs.append(positions[value])
            means.append(mean)
            lows.append(lo)
            highs.append(hi)
        if categorical:
            shift = (k - 0.5) * 0.12
            ax.errorbar([x + shift for x in xs], means,
                        yerr=[[m - lo for m, lo in zip(means, lows)],
                              [hi - m for m, hi in zip(means, highs)]],
                        fmt="o", color=color, label=label, capsize=4)
        else:
            ax.plot(xs, means, "o-", color=color, label=label)
            ax.fill_between(xs, lows, highs, color=color, alpha=0.2, linewidth=0)
    if categorical:
        ax.set_xticks(range(len(values)), [str(v) for v in values])
    elif swept == "density" and all(float(v) > 0 for v in values):
        ax.set_xscale("log", base=2)
        ax.set_xticks([float(v) for v in values], [f"{float(v):g}" for v in values])
    ax.set_xlabel({"density": "density multiplier", "size": "size multiplier"}.get(swept, swept))
    ax.set_ylabel("average reward (95% CI)")
    ax.grid(alpha=0.3)
    ax.legend()
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_pareto(rows: Sequence[dict[str, Any]], path: Path, title: str = "") -> Path:
    """Reward gain over PPO against seconds per step, with the Pareto front marked.

    Args:
        rows: cost rows: PPO-MPC rows carry ``horizon``, ``trajectories``, ``elites``,
            ``seconds_per_step``, ``reward_gain`` ({mean, ci95}) and ``pareto``; the PPO
            row gives the reference cost (gain 0).
        path: the PNG to write (atomically).
        title: figure title.

    Returns:
        ``path``.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    mpc = [r for r in rows if r["method"] == "ppo-mpc" and r.get("seconds_per_step")
           and r.get("reward_gain") is not None]
    objects = list(dict.fromkeys(r.get("object") for r in rows))
    markers = dict(zip(objects, "o^sDv<>p"))
    for r in mpc:
        x, g = r["seconds_per_step"], r["reward_gain"]
        lo, hi = g["ci95"]
        yerr = None if lo is None else [[g["mean"] - lo], [hi - g["mean"]]]
        ax.errorbar([x], [g["mean"]], yerr=yerr, fmt=markers.get(r.get("object"), "o"),
                    color="C3" if r.get("pareto") else "C7", capsize=3, alpha=0.9,
                    markersize=8 if r.get("pareto") else 6)
        where = f"{r.get('object')} " if len(objects) > 1 else ""
        ax.annotate(f"{where}H{r['horizon']} N{r['trajectories']} E{r['elites']}",
                    (x, g["mean"]), textcoords="offset points", xytext=(4, 4), fontsize=7)
    for k, obj in enumerate(objects):
        front = sorted((r["seconds_per_step"], r["reward_gain"]["mean"]) for r in mpc
                       if r.get("pareto") and r.get("object") == obj)
        if front:
            ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="C3",
                    linewidth=1.5, marker=markers.get(obj, "o"), markersize=9,
                    markerfacecolor="none", label="Pareto front" if k == 0 else None)
    ppo_rows = [r for r in rows if r["method"] == "ppo" and r.get("seconds_per_step")]
    if ppo_rows:
        ax.scatter([r["seconds_per_step"] for r in ppo_rows], [0.0] * len(ppo_rows),
                   marker="s", color="C0", label="PPO (gain 0)", zorder=3)
    ax.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
    if mpc or ppo_rows:
        ax.set_xscale("log")
    ax.set_xlabel("seconds per control step (1 env, controller + simulator)")
    ax.set_ylabel("average reward gain over PPO (95% CI)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
