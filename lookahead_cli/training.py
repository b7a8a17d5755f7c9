"""The core side of policy training: progress, metrics, TensorBoard, the context.

A policy plugin's trainer reports through ``ctx.log(step, metrics)``; the
:class:`TrainingMonitor` here turns every call into a ``metrics.jsonl`` row (with the
global ``step``), TensorBoard scalars, a live progress display (steps, steps/s, episode
reward, consecutive successes, ETA) and, every few minutes, a refreshed learning-curve
PNG. On a terminal the display is a rich progress bar; otherwise (a background run
writing to a log file) it prints one line every ``print_every_s`` seconds.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import torch
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeRemainingColumn,
)

from .contracts import TrainContext
from .errors import UserError
from .runs import RunDir, StopFlag, atomic_write_text

__all__ = ["StopFlag", "TrainingMonitor", "find_resume_checkpoint", "make_context",
           "transition_sink", "trim_metrics"]

#: Metric keys the display shows, with how they are named there.
REWARD_KEY = "episode_reward"
SUCCESS_KEY = "consecutive_successes"


def _fmt(value: float | None, spec: str = ".2f") -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


def _eta(seconds: float) -> str:
    if not math.isfinite(seconds) or seconds < 0:
        return "-:--:--"
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class TrainingMonitor:
    """Records and shows training progress.

    Args:
        run: the run directory.
        total_steps: the step the run trains to.
        start_step: the step it starts from (non-zero when resumed).
        console: where the display goes (stderr).
        tensorboard: write TensorBoard events to ``<run>/tensorboard``.
        print_every_s: seconds between plain log lines when not on a terminal.
        plot_every_s: seconds between learning-curve refreshes (0: only at the end).
    """

    def __init__(
        self, run: RunDir, total_steps: int, start_step: int, console: Console,
        tensorboard: bool = True, print_every_s: float = 30.0, plot_every_s: float = 300.0,
    ) -> None:
        self.run = run
        self.total = int(total_steps)
        self.start_step = int(start_step)
        self.step = int(start_step)
        self.console = console
        self.print_every_s = print_every_s
        self.plot_every_s = plot_every_s
        self.last: dict[str, float] = {}
        self._t0 = time.perf_counter()
        self._last_print = self._t0
        self._last_plot = self._t0
        self._tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(
                log_dir=str(run.file("tensorboard")),
                purge_step=self.start_step if self.start_step > 0 else None,
            )
        self._progress: Progress | None = None
        self._task: Any = None

    # -- context manager ----------------------------------------------------------------

    def __enter__(self) -> TrainingMonitor:
        if self.console.is_terminal:
            self._progress = Progress(
                TextColumn("[bold]train[/]"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[sps]} steps/s"),
                TextColumn("reward {task.fields[reward]}"),
                TextColumn("successes {task.fields[succ]}"),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=self.console,
            )
            self._progress.start()
            self._task = self._progress.add_task("train", total=self.total,
                                                 completed=self.start_step, sps="-",
                                                 reward="-", succ="-")
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the display and flush TensorBoard."""
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
        if self._tb is not None:
            self._tb.flush()
            self._tb.close()
            self._tb = None

    # -- logging ------------------------------------------------------------------------

    @property
    def steps_per_s(self) -> float:
        """Steps per second of this session (a resumed run counts from where it began)."""
        elapsed = time.perf_counter() - self._t0
        return (self.step - self.start_step) / elapsed if elapsed > 0 else float("nan")

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self._t0

    def log(self, step: int, metrics: dict[str, Any]) -> None:
        """Record one row of metrics at global ``step`` and refresh the display."""
        self.step = int(step)
        clean = {k: float(v) for k, v in metrics.items()
                 if isinstance(v, (int, float)) and math.isfinite(float(v))}
        clean["wall_s"] = self.elapsed_s
        self.last = clean
        self.run.log_metrics({"step": self.step, **clean})
        if self._tb is not None:
            for key, value in clean.items():
                self._tb.add_scalar(f"train/{key}", value, self.step)
        sps = self.steps_per_s
        reward, succ = clean.get(REWARD_KEY), clean.get(SUCCESS_KEY)
        if self._progress is not None:
            self._progress.update(self._task, completed=min(self.step, self.total),
                                  sps=_fmt(sps, ".0f"), reward=_fmt(reward),
                                  succ=_fmt(succ))
        now = time.perf_counter()
        if self._progress is None and (now - self._last_print >= self.print_every_s
                                       or self.step >= self.total):
            self._last_print = now
            self.console.print(self.line(), highlight=False, soft_wrap=True)
        if self.plot_every_s > 0 and now - self._last_plot >= self.plot_every_s:
            self._last_plot = now
            self.plot()

    def line(self) -> str:
        """One plain progress line."""
        sps = self.steps_per_s
        eta = (self.total - self.step) / sps if sps and sps > 0 else float("nan")
        return (f"step {self.step}/{self.total} | {_fmt(sps, '.0f')} steps/s | "
                f"reward {_fmt(self.last.get(REWARD_KEY))} | "
                f"successes {_fmt(self.last.get(SUCCESS_KEY))} | ETA {_eta(eta)}")

    def plot(self) -> Path | None:
        """Write ``learning_curve.png`` from ``metrics.jsonl`` (None without episodes)."""
        from .plots.training import plot_learning_curve

        return plot_learning_curve(self.run.read_metrics(), self.run.file("learning_curve.png"))


def trim_metrics(run: RunDir, step: int) -> int:
    """Drop ``metrics.jsonl`` rows logged after ``step`` (resume from an older checkpoint).

    Returns:
        How many rows were dropped.
    """
    rows = run.read_metrics()
    keep = [r for r in rows if float(r.get("step", 0)) <= step]
    if len(keep) != len(rows):
        atomic_write_text(run.file("metrics.jsonl"),
                          "".join(json.dumps(r, default=float) + "\n" for r in keep))
    return len(rows) - len(keep)


def find_resume_checkpoint(run_dir: Path, role: str = "--resume") -> Path:
    """The checkpoint to resume ``run_dir`` from: ``checkpoints/last``, else the newest.

    Raises:
        UserError: the run has no checkpoint (the line starts with ``role``).
    """
    ckpts = Path(run_dir) / "checkpoints"
    last = ckpts / "last"
    if last.is_dir():
        return last
    others = sorted(p for p in ckpts.glob("step_*") if p.is_dir())
    if others:
        return others[-1]
    raise UserError(f"{role}: {run_dir} has no checkpoint to start from (looked in {ckpts})")


def checkpoint_step(path: Path) -> int:
    """The step recorded in a checkpoint's ``trainer.json`` (0 when unreadable)."""
    try:
        return int(json.loads((Path(path) / "trainer.json").read_text()).get("step", 0))
    except (OSError, ValueError, json.JSONDecodeError):
        return 0


@contextlib.contextmanager
def transition_sink(
    path: Path | None, layout: Any, action_size: int, goal_size: int, num_envs: int,
    attrs: dict[str, Any], max_transitions: int | None = None,
) -> Iterator[Callable[..., None] | None]:
    """A dataset writer's ``add`` for the training transitions, or ``None``.

    Args:
        path: the HDF5 file (``None``: keep nothing).
        layout, action_size, goal_size, num_envs: what the writer needs.
        attrs: dataset attributes (simulator, options, seed, ...).
        max_transitions: stop writing after this many (``None``: all).
    """
    if path is None:
        yield None
        return
    from .data.writer import TransitionWriter

    writer = TransitionWriter(path, layout=layout, action_size=action_size,
                              goal_size=goal_size, num_envs=num_envs, attrs=attrs)
    with writer:
        yield limit_sink(writer.add, num_envs, max_transitions)


def limit_sink(add: Callable[..., None], num_envs: int,
               max_transitions: int | None) -> Callable[..., None]:
    """Wrap ``add`` so it stops once ``max_transitions`` transitions were written."""
    if max_transitions is None:
        return add
    written = [0]

    def limited(*batch: Any) -> None:
        if written[0] >= max_transitions:
            return
        add(*batch)
        written[0] += num_envs

    return limited


def make_context(
    run: RunDir, total_steps: int, device: torch.device, seed: int,
    resume_from: Path | None, monitor: TrainingMonitor, stop: Callable[[], bool],
    sink: Callable[..., None] | None, init_from: Path | None = None,
) -> TrainContext:
    """The :class:`TrainContext` a policy plugin's ``train`` gets."""
    return TrainContext(run_dir=run.path, total_steps=int(total_steps), device=device,
                        seed=int(seed), resume_from=resume_from, log=monitor.log,
                        should_stop=stop, transition_sink=sink, init_from=init_from)
