"""The consoles every layer shares: progress, logs and errors on stderr, reports on stdout.

Progress goes to stderr so that ``--json`` leaves stdout to the report alone. Every long
stage makes its progress display with :func:`progress_display`: a rich bar on a terminal,
and in a log file (a background run, ``nohup``) a plain line per task every 30 seconds
and at the end, so that a log shows how far a run has come.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rich.console import Console
from rich.progress import Progress, ProgressColumn, TaskID

#: Progress bars, notes and errors.
err_console = Console(stderr=True)
#: The report a command prints (Markdown or JSON).
out_console = Console()

#: Seconds between progress lines when stderr is not a terminal.
LOG_EVERY_S = 30.0


def progress_display(*columns: str | ProgressColumn, console: Console | None = None,
                     transient: bool = False, every_s: float = LOG_EVERY_S) -> Progress:
    """A :class:`rich.progress.Progress` with ``columns`` on a terminal; on anything else
    a :class:`LogProgress` that prints plain lines instead of redrawing a bar."""
    console = console or err_console
    if console.is_terminal:
        return Progress(*columns, console=console, transient=transient)
    return LogProgress(console, every_s)


class LogProgress(Progress):
    """Progress for a log: the tasks are tracked as by rich (elapsed time, speed, time
    left) but nothing is redrawn; a line per task is printed at most every ``every_s``
    seconds while it advances, and once more when the display stops.

    The line: ``description: completed/total (percent), elapsed m:ss, left m:ss`` and the
    task's extra fields as ``name=value``.
    """

    def __init__(self, console: Console, every_s: float = LOG_EVERY_S,
                 get_time: Callable[[], float] | None = None) -> None:
        super().__init__(console=console, disable=True, get_time=get_time)
        self.every_s = float(every_s)
        self._printed: dict[TaskID, float] = {}
        self._last: dict[TaskID, str] = {}

    def update(self, task_id: TaskID, **kwargs: Any) -> None:  # type: ignore[override]
        super().update(task_id, **kwargs)
        self._maybe_print(task_id)

    def advance(self, task_id: TaskID, advance: float = 1) -> None:
        super().advance(task_id, advance)
        self._maybe_print(task_id)

    def stop(self) -> None:
        for task_id in list(self._tasks):
            if self.describe(task_id) != self._last.get(task_id):
                self._print(task_id)
        super().stop()

    def _maybe_print(self, task_id: TaskID) -> None:
        now = self.get_time()
        if now - self._printed.get(task_id, -float("inf")) >= self.every_s or (
                self._tasks[task_id].finished and task_id in self._printed):
            self._print(task_id)

    def _print(self, task_id: TaskID) -> None:
        self._printed[task_id] = self.get_time()
        self._last[task_id] = line = self.describe(task_id)
        self.console.print(line, highlight=False, markup=False, soft_wrap=True)

    def describe(self, task_id: TaskID) -> str:
        """One line on the task's progress."""
        task = self._tasks[task_id]
        done = f"{int(task.completed):,}"
        if task.total:
            done += f"/{int(task.total):,} ({100.0 * task.completed / task.total:.0f}%)"
        parts = [f"{task.description}: {done}", f"elapsed {_clock(task.elapsed)}"]
        if task.total and not task.finished and task.time_remaining is not None:
            parts.append(f"left {_clock(task.time_remaining)}")
        parts += [f"{key}={value}" for key, value in task.fields.items()]
        return ", ".join(parts)


def _clock(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    s = int(seconds)
    if s >= 3600:
        return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"
    return f"{s // 60}:{s % 60:02d}"
