"""Where the cells of a sweep run: this process, a local process pool, or a Ray cluster.

Every executor runs :func:`~lookahead_cli.sweeps.cells.execute_cell` (which writes the
cell's result file and returns its record or its failure) and offers the same four
calls to the sweep runner: :meth:`Executor.submit`, :meth:`Executor.wait`,
:meth:`Executor.outcome` and :meth:`Executor.close`. :meth:`Executor.outcome` raises
only when the worker itself was lost (a killed process, a lost Ray node); the runner
counts that as a failed attempt of the cell.

Ray is imported only when ``--executor ray`` is chosen.
"""

from __future__ import annotations

import abc
import concurrent.futures as cf
import multiprocessing
import os
import signal
from typing import Any

from ..errors import UserError
from .cells import Cell, CellFn, execute_cell

#: The install hint shown when Ray is missing.
RAY_HINT = "pip install lookahead[ray]"


class Executor(abc.ABC):
    """Runs cells and hands back their outcomes.

    Attributes:
        name: ``inline``, ``local`` or ``ray``.
        slots: how many cells the runner keeps in flight at once.
    """

    name: str = ""
    slots: int = 1

    @abc.abstractmethod
    def submit(self, fn: CellFn, cell: Cell, cells_dir: str, attempt: int) -> Any:
        """Start ``cell``; returns a handle for :meth:`wait` and :meth:`outcome`."""

    @abc.abstractmethod
    def wait(self, handles: list[Any], timeout: float | None) -> list[Any]:
        """The handles among ``handles`` that are done (at least one unless timed out)."""

    @abc.abstractmethod
    def outcome(self, handle: Any) -> dict[str, Any]:
        """What :func:`execute_cell` returned for a done handle.

        Raises:
            Exception: the worker was lost before it returned (any type).
        """

    def close(self, cancel: bool = False) -> None:
        """Release workers; ``cancel`` drops cells not yet started."""

    def describe(self) -> dict[str, Any]:
        """What to record in the manifest."""
        return {"executor": self.name, "slots": self.slots}

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close(cancel=exc[0] is not None)


class _Done:
    """A finished inline call (a handle that is always done)."""

    def __init__(self, value: dict[str, Any]) -> None:
        self.value = value


class InlineExecutor(Executor):
    """Runs each cell in this process when it is submitted (``--workers 0``: debugging)."""

    name = "inline"

    def __init__(self, threads: int | None = None) -> None:
        self.slots = 1
        self.threads = threads

    def submit(self, fn: CellFn, cell: Cell, cells_dir: str, attempt: int) -> _Done:
        return _Done(execute_cell(fn, cell, cells_dir, attempt, self.threads))

    def wait(self, handles: list[Any], timeout: float | None) -> list[Any]:
        return list(handles)

    def outcome(self, handle: _Done) -> dict[str, Any]:
        return handle.value


def _pool_worker_init(threads: int) -> None:
    """Pool worker set-up: leave Ctrl-C to the driver; ``threads`` torch threads.

    torch reads ``OMP_NUM_THREADS`` when it is first imported, which in a fresh
    (spawned) worker is after this runs.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)


class LocalExecutor(Executor):
    """A pool of ``workers`` processes on this machine (the default executor).

    Workers are started with ``spawn`` (no state inherited from the driver: safe with
    torch and PyBullet); a pool whose worker died is rebuilt before the next cell is
    submitted.

    Args:
        workers: number of worker processes (at least 1).
        threads: torch threads per worker.
    """

    name = "local"

    def __init__(self, workers: int, threads: int = 1) -> None:
        if workers < 1:
            raise UserError(f"--workers {workers}: a process pool needs at least 1 worker")
        self.slots = workers
        self.threads = max(1, threads)
        self._pool: cf.ProcessPoolExecutor | None = None

    def _get_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(
                max_workers=self.slots,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_pool_worker_init,
                initargs=(self.threads,),
            )
        return self._pool

    def submit(self, fn: CellFn, cell: Cell, cells_dir: str, attempt: int) -> cf.Future:
        try:
            return self._get_pool().submit(execute_cell, fn, cell, cells_dir, attempt,
                                           self.threads)
        except cf.process.BrokenProcessPool:
            self._discard_pool()
            return self._get_pool().submit(execute_cell, fn, cell, cells_dir, attempt,
                                           self.threads)

    def wait(self, handles: list[Any], timeout: float | None) -> list[Any]:
        done, _ = cf.wait(handles, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return list(done)

    def outcome(self, handle: cf.Future) -> dict[str, Any]:
        try:
            return handle.result()
        except cf.process.BrokenProcessPool:
            self._discard_pool()
            raise

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self, cancel: bool = False) -> None:
        """Release the pool; ``cancel`` also stops the cells still running.

        ``ProcessPoolExecutor.shutdown`` never stops a running task, and the workers
        ignore SIGINT, so on ``cancel`` (a second Ctrl-C, or an error) each worker is
        terminated: otherwise the interpreter would wait at exit for cells that were
        abandoned; a worker still alive 5 s after SIGTERM is killed. Their cells keep
        no record and run again on resume.
        """
        if self._pool is None:
            return
        pool, self._pool = self._pool, None
        workers = list((getattr(pool, "_processes", None) or {}).values()) if cancel else []
        pool.shutdown(wait=False if cancel else True, cancel_futures=cancel)
        for proc in workers:
            if proc.is_alive():
                proc.terminate()
        for proc in workers:
            proc.join(timeout=5)
        for proc in workers:  # one that outlived SIGTERM (CI saw it once): SIGKILL
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=10)  # reaping a killed process can lag on a loaded machine

    def describe(self) -> dict[str, Any]:
        return {"executor": self.name, "workers": self.slots, "threads_per_worker": self.threads}


def import_ray() -> Any:
    """Import Ray, or fail in one line that says how to install it.

    Raises:
        UserError: Ray is not installed.
    """
    try:
        import ray
    except ImportError as exc:
        raise UserError(
            f"--executor ray needs Ray, which is not installed here ({exc}); install the "
            f"optional extra: {RAY_HINT}"
        ) from exc
    return ray


class RayExecutor(Executor):
    """Each cell a Ray task (``--executor ray``), on a local instance or a cluster.

    Ray's own task retries are off: the sweep runner counts attempts (a lost node shows
    up as a failed attempt and the cell is resubmitted). On a cluster of several
    machines the run directory must be on a file system every node shares so that each
    task writes its result file where the driver reads it; where it is not, the driver
    writes the record it gets back.

    Args:
        address: ``None`` starts a local Ray instance (or reuses the one already started
            in this process); ``auto`` joins the cluster this machine belongs to;
            ``HOST:PORT`` joins that cluster.
        cpus_per_cell: CPUs Ray reserves for each cell (and torch threads it uses).
        slots: cells kept in flight at once; ``None`` takes the cluster's CPUs divided by
            ``cpus_per_cell``.
        init_kwargs: more keyword arguments for ``ray.init`` (tests pass
            ``num_cpus=1, include_dashboard=False``).

    Raises:
        UserError: Ray is not installed, or the cluster cannot be reached.
    """

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        cpus_per_cell: int = 1,
        slots: int | None = None,
        init_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self.ray = import_ray()
        self.address = address
        self.cpus_per_cell = max(1, int(cpus_per_cell))
        self._started_here = False
        if not self.ray.is_initialized():
            kwargs = {"include_dashboard": False, "log_to_driver": True, **(init_kwargs or {})}
            if address is not None:
                kwargs["address"] = address
            try:
                self.ray.init(**kwargs)
            except Exception as exc:  # noqa: BLE001 - connection failures of every kind
                where = f"the Ray cluster at {address}" if address else "a local Ray instance"
                raise UserError(f"cannot start or reach {where}: {type(exc).__name__}: "
                                f"{str(exc).splitlines()[0] if str(exc) else ''}") from exc
            self._started_here = True
        if slots is None:
            cpus = int(self.ray.cluster_resources().get("CPU", 1))
            slots = max(1, cpus // self.cpus_per_cell)
        self.slots = max(1, int(slots))
        self._remote = self.ray.remote(num_cpus=self.cpus_per_cell, max_retries=0)(
            execute_cell
        )

    def submit(self, fn: CellFn, cell: Cell, cells_dir: str, attempt: int) -> Any:
        return self._remote.remote(fn, cell, cells_dir, attempt, self.cpus_per_cell)

    def wait(self, handles: list[Any], timeout: float | None) -> list[Any]:
        done, _ = self.ray.wait(list(handles), num_returns=1, timeout=timeout)
        return list(done)

    def outcome(self, handle: Any) -> dict[str, Any]:
        return self.ray.get(handle)

    def close(self, cancel: bool = False) -> None:
        if self._started_here:
            self.ray.shutdown()
            self._started_here = False

    def describe(self) -> dict[str, Any]:
        return {"executor": self.name, "address": self.address or "local",
                "cpus_per_cell": self.cpus_per_cell, "slots": self.slots}


def make_executor(
    kind: str,
    workers: int | None = None,
    address: str | None = None,
    threads: int | None = None,
    init_kwargs: dict[str, Any] | None = None,
) -> Executor:
    """The executor a command's flags select.

    Args:
        kind: ``local`` (process pool; ``workers == 0`` runs in this process) or ``ray``.
        workers: pool size (``local``) or cells in flight (``ray``); ``None``: the CPU
            count for ``local``, the cluster's capacity for ``ray``.
        address: Ray cluster address (``ray`` only).
        threads: torch threads per cell; ``None``: the CPUs shared out over the workers.
        init_kwargs: more ``ray.init`` arguments (``ray`` only).

    Raises:
        UserError: an unknown kind, ``--address`` without Ray, or Ray missing.
    """
    cpus = os.cpu_count() or 1
    if kind == "local":
        if address is not None:
            raise UserError("--address is for --executor ray; the local pool needs none")
        n = cpus if workers is None else workers
        per = threads if threads is not None else max(1, cpus // max(1, n))
        if n == 0:
            return InlineExecutor(threads=threads)
        return LocalExecutor(n, per)
    if kind == "ray":
        return RayExecutor(address=address, cpus_per_cell=threads or 1, slots=workers or None,
                           init_kwargs=init_kwargs)
    raise UserError(f"--executor {kind!r}: choose local or ray")
