"""Predicted against true trajectories of a dynamics model on a held-out episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..contracts import StateLayout
from . import save_figure

#: Components drawn, in order, with at most this many of their values each.
PLOTTED = (("joint_pos", 3, "rad"), ("joint_vel", 3, "rad/s"), ("object_pos", 3, "m"),
           ("object_quat", 4, ""), ("object_linvel", 3, "m/s"), ("object_angvel", 3, "rad/s"))


def plot_trajectory(traj: dict[str, np.ndarray], layout: StateLayout, path: Path,
                    dt: float | None = None, restart_every: int = 20,
                    title: str = "") -> Path:
    """One panel per component: true (solid), one-step (dotted), open loop (dashed).

    Args:
        traj: ``true``, ``one_step``, ``open_loop`` arrays ``[T, S]`` from
            :func:`lookahead_cli.data.model_errors.trajectory`.
        layout: the state layout.
        path: the PNG to write (atomically).
        dt: seconds per step for the x axis (steps when ``None``).
        restart_every: the open-loop restart period (drawn as light vertical lines).
        title: the figure title.
    """
    import matplotlib.pyplot as plt

    panels = [(n, k, u) for n, k, u in PLOTTED if layout.has(n)]
    if not panels:  # a layout with other names: draw its first components
        panels = [(n, 3, "") for n in layout.names if n != "prev_action"][:6]
    steps = len(traj["true"])
    x = np.arange(1, steps + 1) * (dt or 1.0)
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.2 * len(panels)), sharex=True,
                             squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (name, count, unit) in zip(axes[:, 0], panels):
        s = layout.slice(name)
        for j, i in enumerate(range(s.start, min(s.stop, s.start + count))):
            c = colors[j % len(colors)]
            ax.plot(x, traj["true"][:, i], color=c, lw=1.6, label="true" if j == 0 else None)
            ax.plot(x, traj["one_step"][:, i], color=c, lw=1.0, ls=":",
                    label="one step" if j == 0 else None)
            ax.plot(x, traj["open_loop"][:, i], color=c, lw=1.0, ls="--",
                    label=f"open loop (restart every {restart_every})" if j == 0 else None)
        for t in range(0, steps, restart_every):
            ax.axvline((t + 0.5) * (dt or 1.0), color="0.85", lw=0.6, zorder=0)
        ax.set_ylabel(f"{name}\n{unit}" if unit else name)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("time (s)" if dt else "step")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
