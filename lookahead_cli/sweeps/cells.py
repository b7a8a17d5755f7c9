"""Cells of a sweep, their ids, and the result files that make a sweep resumable.

A *cell* is one point of a grid: a resolved, JSON-able config that fully determines what
the cell computes. Its id is a hash of that config, so the same cell in a later run of
the same grid has the same id, and a cell whose config changed (another policy, another
seed) gets a new one. Each finished cell has its own result file,
``<run>/cells/<id>.json``, written atomically by whoever ran it; a later run of the same
grid in the same run directory loads those files and runs only the cells without one.
A cell that failed leaves ``<run>/cells/<id>.error.json`` (its last error), which never
counts as finished.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import socket
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..runs import atomic_write_json

#: Hex digits of the sha256 kept in a cell id (64 bits: collisions are not a concern
#: for grids of thousands of cells).
ID_LENGTH = 16

#: A cell function: resolved config in, JSON-able result out. It must be a module-level
#: function so that worker processes and Ray tasks can import it.
CellFn = Callable[[dict[str, Any]], dict[str, Any]]


def canonical_json(obj: Any) -> str:
    """``obj`` as JSON with sorted keys and no spaces (floats as Python repr).

    Raises:
        TypeError: for a value JSON cannot hold (the config must be plain data).
        ValueError: for a NaN or infinite float.
    """
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def cell_id(config: dict[str, Any]) -> str:
    """The id of a cell: the first :data:`ID_LENGTH` hex digits of sha256(config)."""
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()[:ID_LENGTH]


@dataclass(frozen=True)
class Cell:
    """One point of a grid.

    Attributes:
        params: the swept values this cell stands for, as the report shows them
            (``{"density": 2.0}``); part of the hashed config too.
        config: everything that determines the result (plain JSON data).
    """

    params: dict[str, Any]
    config: dict[str, Any]
    id: str = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", cell_id({"params": self.params, "config": self.config}))

    def label(self) -> str:
        """``density=2 (3fa2c1...)``: the swept values and the id, for messages."""
        values = " ".join(f"{k}={_show(v)}" for k, v in self.params.items())
        return f"{values} ({self.id})" if values else self.id


def _show(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


# --------------------------------------------------------------------------- results


def result_path(cells_dir: Path, cid: str) -> Path:
    return Path(cells_dir) / f"{cid}.json"


def error_path(cells_dir: Path, cid: str) -> Path:
    return Path(cells_dir) / f"{cid}.error.json"


def load_result(cells_dir: Path, cell: Cell) -> dict[str, Any] | None:
    """The finished record of ``cell`` in ``cells_dir``, or ``None``.

    A file that cannot be read, is not JSON, or belongs to another config counts as
    missing (the cell runs again and its file is replaced).
    """
    path = result_path(cells_dir, cell.id)
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("id") != cell.id:
        return None
    if record.get("config") != cell.config or record.get("params") != cell.params:
        return None
    if not isinstance(record.get("result"), dict):
        return None
    return record


def write_result(cells_dir: Path, record: dict[str, Any]) -> Path:
    """Write a finished record atomically and remove the cell's stale error file."""
    path = result_path(cells_dir, record["id"])
    atomic_write_json(path, record)
    stale = error_path(cells_dir, record["id"])
    if stale.exists():
        stale.unlink(missing_ok=True)
    return path


def write_error(cells_dir: Path, cell: Cell, outcome: dict[str, Any]) -> Path:
    """Record the last failure of ``cell`` (never read as a finished result)."""
    path = error_path(cells_dir, cell.id)
    atomic_write_json(path, {"id": cell.id, "params": cell.params, "config": cell.config,
                             **{k: outcome.get(k) for k in
                                ("error", "traceback", "attempt", "host", "seconds")}})
    return path


# --------------------------------------------------------------------------- execution


def _jsonable(result: Any) -> dict[str, Any]:
    if not isinstance(result, dict):
        raise TypeError(f"a cell function must return a dict, got {type(result).__name__}")
    json.dumps(result, allow_nan=True, default=_reject)
    return result


def _reject(obj: Any) -> Any:
    raise TypeError(f"a cell result holds {type(obj).__name__}, which JSON cannot hold")


def execute_cell(
    fn: CellFn,
    cell: Cell,
    cells_dir: str | None,
    attempt: int = 1,
    threads: int | None = None,
) -> dict[str, Any]:
    """Run one cell where it is scheduled (this process, a pool worker, a Ray task).

    On success the result file is written here (so a cell finished on a cluster node
    with the run directory on a shared file system is on disk even if the driver dies)
    and the record is returned; on an exception the failure is returned, not raised, so
    that no executor has to carry exceptions across processes.

    Args:
        fn: the cell function.
        cell: the cell.
        cells_dir: where result files go, or ``None`` to leave writing to the caller.
        attempt: 1 for the first try, 2 for the first retry, ...
        threads: torch threads for this cell, if set (applied when torch is loaded;
            pool workers and Ray tasks also get ``OMP_NUM_THREADS``).

    Returns:
        ``{"ok": True, "record": {...}}`` or ``{"ok": False, "error": "Type: message",
        "traceback": "...", "attempt", "host", "seconds"}``.
    """
    if threads is not None and "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(max(1, int(threads)))
    host = socket.gethostname()
    started = time.perf_counter()
    try:
        result = _jsonable(fn(dict(cell.config)))
    except Exception as exc:  # noqa: BLE001 - every failure is reported, none escapes
        text = str(exc).strip().splitlines()
        return {
            "ok": False,
            "id": cell.id,
            "error": f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__,
            "traceback": traceback.format_exc(),
            "attempt": attempt,
            "host": host,
            "pid": os.getpid(),
            "seconds": time.perf_counter() - started,
        }
    record = {
        "id": cell.id,
        "params": cell.params,
        "config": cell.config,
        "result": result,
        "attempt": attempt,
        "seconds": time.perf_counter() - started,
        "host": host,
        "pid": os.getpid(),
        "finished": _dt.datetime.now(_dt.UTC).isoformat(),
    }
    written = False
    if cells_dir is not None:
        try:
            write_result(Path(cells_dir), record)
            written = True
        except OSError:
            written = False  # not shared with the driver: the driver writes it
    return {"ok": True, "id": cell.id, "record": record, "written": written}
