"""Running a grid from a command: executor, Ctrl-C, progress bar and messages on stderr."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from ..console import progress_display
from ..runs import RunDir, StopFlag
from .cells import Cell, CellFn
from .executors import Executor, make_executor
from .options import SweepOptions
from .runner import SweepOutcome, run_cells


def executor_for(options: SweepOptions, init_kwargs: dict[str, Any] | None = None) -> Executor:
    """The executor ``options`` select (Ray is imported and started here, if chosen).

    Raises:
        UserError: Ray missing or unreachable, or options that do not fit the executor.
    """
    return make_executor(options.executor, options.workers, options.address,
                         options.torch_threads, init_kwargs=init_kwargs)


def run_sweep(
    run: RunDir,
    cells: list[Cell],
    fn: CellFn,
    executor: Executor,
    retries: int,
    console: Console,
) -> SweepOutcome:
    """Run ``cells`` into ``run.path / "cells"`` on ``executor`` (closed at the end).

    Prints one line for skipped cells, one per retry and failure, and a progress bar
    (all on ``console``, stderr); records the executor and the counts in the manifest.
    Ctrl-C stops submitting cells and waits for the ones in flight (a second Ctrl-C
    abandons them).
    """
    cells_dir = Path(run.path) / "cells"
    total = len(cells)
    progress = progress_display(TextColumn("cells"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), console=console, transient=True)
    state = {"skipped": 0}

    def say(text: str) -> None:
        console.print(text, highlight=False, markup=False, soft_wrap=True)

    def on_event(kind: str, cell: Cell | None, info: dict[str, Any]) -> None:
        if kind == "skipped":
            state["skipped"] += 1
            progress.advance(task)
        elif kind == "finished":
            progress.advance(task)
        elif kind == "retry":
            say(f"cell {cell.label()} failed (attempt {info['attempt']}/{info['of']}): "
                f"{info['error']}; retrying")
        elif kind == "failed":
            progress.advance(task)
            say(f"cell {cell.label()} failed after {info['attempt']} attempt(s): "
                f"{info['error']}")
        elif kind == "stopping":
            say(f"stopping: waiting for {info['in_flight']} running cell(s), "
                f"{info['not_started']} not started (Ctrl-C again abandons them)")

    run.note(sweep=executor.describe())
    with StopFlag() as stop, executor, progress:
        task = progress.add_task("cells", total=total)
        outcome = run_cells(cells, fn, cells_dir, executor, retries=retries,
                            on_event=on_event, should_stop=stop)
    if outcome.skipped:
        say(f"skipped {outcome.skipped} of {total} cells already finished in {cells_dir}")
    run.note(sweep={**executor.describe(), **outcome.summary(total)})
    return outcome
