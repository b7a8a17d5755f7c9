"""Learning curves of a training run: episode reward and consecutive successes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import save_figure


def plot_learning_curve(rows: list[dict[str, Any]], path: Path, title: str = "") -> Path | None:
    """Episode reward and consecutive successes against steps, as a PNG; with a goal
    curriculum, a third panel shows its widest goal distance, with a line at each stage
    (and its training success tolerance when it tightens one, and on a second axis the
    value of a simulator option its schedule steps).

    Args:
        rows: ``metrics.jsonl`` rows (each with ``step``; episode metrics where known).
        path: the PNG to write (atomically).
        title: figure title.

    Returns:
        The path, or ``None`` when no row has an episode reward yet.
    """
    import matplotlib.pyplot as plt

    pts = [(r["step"], r["episode_reward"], r.get("consecutive_successes"))
           for r in rows if "step" in r and "episode_reward" in r]
    if not pts:
        return None
    pts.sort(key=lambda p: p[0])
    steps = [p[0] for p in pts]
    levels = sorted((r["step"], r["curriculum_max_angle"], int(r.get("curriculum_stage", 0)))
                    for r in rows if "step" in r and "curriculum_max_angle" in r)
    fig, axes = plt.subplots(3 if levels else 2, 1, figsize=(7, 8.5 if levels else 6),
                             sharex=True)
    ax_r, ax_s = axes[0], axes[1]
    ax_r.plot(steps, [p[1] for p in pts], color="tab:blue", lw=1.5)
    ax_r.set_ylabel("episode reward\n(mean of recent episodes)")
    ax_r.grid(alpha=0.3)
    succ = [(s, p[2]) for s, p in zip(steps, pts) if p[2] is not None]
    if succ:
        ax_s.plot([s for s, _ in succ], [v for _, v in succ], color="tab:green", lw=1.5)
    ax_s.set_ylabel("consecutive successes")
    ax_s.grid(alpha=0.3)
    if levels:
        ax_c = axes[2]
        ax_c.step([s for s, _, _ in levels], [a for _, a, _ in levels], where="post",
                  color="tab:purple", lw=1.5)
        previous = None
        for s, _, stage in levels:
            if stage != previous:
                name = f"stage {stage}"  # an index into the run's curriculum.stages
                for ax in axes:
                    ax.axvline(s, color="grey", lw=0.8, ls="--")
                ax_c.annotate(name, (s, 0.02), xycoords=("data", "axes fraction"),
                              fontsize=8, rotation=90, va="bottom", ha="right")
                previous = stage
        ax_c.set_ylabel("curriculum: widest\ngoal distance (rad)")
        ax_c.grid(alpha=0.3)
        tolerance = sorted((r["step"], r["curriculum_tolerance"]) for r in rows
                           if "step" in r and "curriculum_tolerance" in r)
        if tolerance:  # a tightening success tolerance: dashed, same axis (rad)
            ax_c.step([s for s, _ in tolerance], [t for _, t in tolerance], where="post",
                      color="tab:orange", lw=1.2, ls="--", label="success tolerance (rad)")
            ax_c.legend(fontsize=8, loc="upper left")
        _plot_schedule(ax_c, rows)
    axes[-1].set_xlabel("environment steps")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, Path(path))


def _plot_schedule(ax: Any, rows: list[dict[str, Any]]) -> None:
    """A curriculum schedule's simulator option (``curriculum_<option>``, e.g.
    ``curriculum_rounding``) against steps, on a second axis of ``ax``."""
    fixed = {"curriculum_stage", "curriculum_max_angle", "curriculum_goal_share",
             "curriculum_tolerance", "curriculum_schedule_share"}
    names = sorted({k for r in rows if "curriculum_schedule_share" in r for k in r
                    if k.startswith("curriculum_") and k not in fixed})
    for name in names[:1]:  # a schedule steps one option
        values = sorted((r["step"], r[name]) for r in rows if "step" in r and name in r)
        twin = ax.twinx()
        twin.step([s for s, _ in values], [v for _, v in values], where="post",
                  color="tab:brown", lw=1.2, ls=":")
        twin.set_ylabel(f"schedule: {name.removeprefix('curriculum_')}", color="tab:brown")
