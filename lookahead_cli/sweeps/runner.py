"""Run a grid of cells on an executor: skip finished cells, retry failed ones.

:func:`run_cells` is the whole sweep loop. It loads the result file of every cell that
already has one (those cells are *skipped*), submits the rest to the executor, keeps at
most ``executor.slots`` of them in flight, and, as each one returns, keeps its record
or counts a failed attempt. A failed cell (its function raised, or its worker died) is
reported through ``on_event`` with its error and submitted again until it has failed
``1 + retries`` times; the other cells go on meanwhile. A stop request (Ctrl-C) submits
nothing more and waits for the cells in flight; whatever finished is on disk, so the
same call later resumes from there.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import UserError
from .cells import Cell, CellFn, load_result, write_error, write_result
from .executors import Executor

#: ``on_event(kind, cell, info)``; kinds: ``skipped``, ``started``, ``finished``,
#: ``retry``, ``failed``, ``stopping``.
EventFn = Callable[[str, Cell | None, dict[str, Any]], None]


@dataclass
class SweepOutcome:
    """What a sweep produced.

    Attributes:
        records: finished records by cell id (loaded or computed), in grid order.
        skipped: cells whose result file was already there.
        ran: cells computed by this call.
        failed: ``(cell, last failure)`` of every cell that used up its attempts.
        attempts: failed attempts per cell id (cells that failed at least once).
        stopped: the sweep was stopped before every cell ran.
        seconds: wall time of the call.
    """

    records: dict[str, dict[str, Any]] = field(default_factory=dict)
    skipped: int = 0
    ran: int = 0
    failed: list[tuple[Cell, dict[str, Any]]] = field(default_factory=list)
    attempts: dict[str, int] = field(default_factory=dict)
    stopped: bool = False
    seconds: float = 0.0

    @property
    def complete(self) -> bool:
        return not self.failed and not self.stopped

    def summary(self, total: int) -> dict[str, Any]:
        """JSON-friendly counts and failures, for reports."""
        return {
            "cells": total,
            "finished": len(self.records),
            "skipped": self.skipped,
            "ran": self.ran,
            "failed": [
                {"id": c.id, "params": c.params, "error": f.get("error"),
                 "attempts": self.attempts.get(c.id, 0)}
                for c, f in self.failed
            ],
            "stopped": self.stopped,
            "seconds": round(self.seconds, 3),
        }


def _check_unique(cells: list[Cell]) -> None:
    seen: dict[str, Cell] = {}
    for cell in cells:
        if cell.id in seen:
            raise UserError(f"the grid holds the same cell twice ({cell.label()}); "
                            "remove the repeated value")
        seen[cell.id] = cell


def _lost_worker(cell: Cell, exc: BaseException, attempt: int) -> dict[str, Any]:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return {"ok": False, "id": cell.id, "attempt": attempt, "host": None, "seconds": None,
            "error": f"worker lost: {type(exc).__name__}{': ' + text if text else ''}",
            "traceback": None}


def run_cells(
    cells: list[Cell],
    fn: CellFn,
    cells_dir: Path,
    executor: Executor,
    retries: int = 1,
    on_event: EventFn | None = None,
    should_stop: Callable[[], bool] | None = None,
    poll_s: float = 0.5,
) -> SweepOutcome:
    """Run every cell of a grid that has no result file yet.

    Args:
        cells: the grid, in report order (ids must be distinct).
        fn: the cell function (module level, importable by workers).
        cells_dir: ``<run>/cells``.
        executor: where the cells run.
        retries: extra attempts for a failed cell (0: fail at the first error).
        on_event: progress callback.
        should_stop: polled between cells; once true nothing more is submitted.
        poll_s: how long one wait for a finished cell lasts before polling again.

    Returns:
        The records, counts and failures.

    Raises:
        UserError: a negative ``retries`` or a cell repeated in the grid.
    """
    if retries < 0:
        raise UserError(f"--retries {retries}: must be 0 or more")
    _check_unique(cells)
    event = on_event or (lambda kind, cell, info: None)
    stop = should_stop or (lambda: False)
    cells_dir = Path(cells_dir)
    cells_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    out = SweepOutcome()
    found: dict[str, dict[str, Any]] = {}
    queue: deque[Cell] = deque()
    for cell in cells:
        record = load_result(cells_dir, cell)
        if record is not None:
            found[cell.id] = record
            out.skipped += 1
            event("skipped", cell, {})
        else:
            queue.append(cell)
    inflight: dict[Any, tuple[Cell, int]] = {}
    announced_stop = False
    while queue or inflight:
        if stop() and not announced_stop:
            announced_stop = True
            out.stopped = bool(queue) or out.stopped
            event("stopping", None, {"in_flight": len(inflight), "not_started": len(queue)})
        while queue and len(inflight) < executor.slots and not stop():
            cell = queue.popleft()
            attempt = out.attempts.get(cell.id, 0) + 1
            handle = executor.submit(fn, cell, str(cells_dir), attempt)
            inflight[handle] = (cell, attempt)
            event("started", cell, {"attempt": attempt})
        if stop() and not inflight:
            out.stopped = out.stopped or bool(queue)
            break
        if not inflight:
            continue
        for handle in executor.wait(list(inflight), timeout=poll_s):
            cell, attempt = inflight.pop(handle)
            try:
                outcome = executor.outcome(handle)
            except Exception as exc:  # noqa: BLE001 - a lost worker is a failed attempt
                outcome = _lost_worker(cell, exc, attempt)
            if outcome.get("ok"):
                record = outcome["record"]
                if not outcome.get("written"):
                    write_result(cells_dir, record)
                found[cell.id] = record
                out.ran += 1
                event("finished", cell, {"seconds": record.get("seconds"), "attempt": attempt})
                continue
            out.attempts[cell.id] = attempt
            write_error(cells_dir, cell, outcome)
            if attempt <= retries:
                event("retry", cell, {"attempt": attempt, "of": retries + 1,
                                      "error": outcome.get("error")})
                queue.append(cell)
            else:
                out.failed.append((cell, outcome))
                event("failed", cell, {"attempt": attempt, "of": retries + 1,
                                       "error": outcome.get("error")})
    out.records = {c.id: found[c.id] for c in cells if c.id in found}
    out.seconds = time.perf_counter() - started
    return out
