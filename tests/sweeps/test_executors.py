"""Executors with a trivial picklable cell function: this process, a pool, Ray.

Ray tests start a local Ray instance at tiny scale (one CPU, no dashboard) once for the
module, and skip with a reason where Ray is not installed.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from lookahead_cli.errors import UserError
from lookahead_cli.sweeps import executors
from lookahead_cli.sweeps.cells import Cell
from lookahead_cli.sweeps.executors import InlineExecutor, LocalExecutor, make_executor
from lookahead_cli.sweeps.runner import run_cells
from tests.sweeps import cellfns

HAVE_RAY = importlib.util.find_spec("ray") is not None
needs_ray = pytest.mark.skipif(not HAVE_RAY, reason="ray is not installed "
                               "(pip install lookahead[ray])")
REPO = Path(__file__).resolve().parents[2]


def grid(n: int, **extra) -> list[Cell]:
    return [Cell({"x": x}, {"x": x, "seed": 5, **extra}) for x in range(n)]


def results(outcome) -> dict:
    return {cid: rec["result"] for cid, rec in outcome.records.items()}


def test_pool_and_inline_agree(tmp_path):
    cells = grid(4)
    inline = run_cells(cells, cellfns.square, tmp_path / "a", InlineExecutor())
    with LocalExecutor(workers=2) as ex:
        pool = run_cells(cells, cellfns.square, tmp_path / "b", ex)
    assert pool.complete and results(pool) == results(inline)
    assert os.getpid() not in {rec["pid"] for rec in pool.records.values()}
    assert {rec["pid"] for rec in inline.records.values()} == {os.getpid()}


def test_make_executor_choices():
    assert isinstance(make_executor("local", workers=0), InlineExecutor)
    pool = make_executor("local", workers=3, threads=2)
    assert isinstance(pool, LocalExecutor) and pool.slots == 3 and pool.threads == 2
    assert make_executor("local").slots == (os.cpu_count() or 1)
    with pytest.raises(UserError, match="--address is for --executor ray"):
        make_executor("local", address="auto")
    with pytest.raises(UserError, match="choose local or ray"):
        make_executor("dask")
    with pytest.raises(UserError, match="at least 1 worker"):
        LocalExecutor(workers=-1)


def test_missing_ray_is_one_line_with_the_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(UserError) as info:
        make_executor("ray")
    message = str(info.value)
    assert "pip install lookahead[ray]" in message and "\n" not in message


KILL_SCRIPT = """
import sys
from lookahead_cli.sweeps.cells import Cell
from lookahead_cli.sweeps.executors import LocalExecutor
from lookahead_cli.sweeps.runner import run_cells
from tests.sweeps import cellfns

cells = [Cell({"x": x}, {"x": x, "seed": 5, "sleep": 0.4}) for x in range(6)]
with LocalExecutor(workers=1) as ex:
    run_cells(cells, cellfns.slow_square, sys.argv[1], ex)
"""


def test_a_killed_sweep_resumes_where_it_stopped(tmp_path):
    cells_dir = tmp_path / "cells"
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(KILL_SCRIPT),
                             str(cells_dir)], cwd=REPO, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while len(list(cells_dir.glob("*.json"))) < 2:
            assert proc.poll() is None, "the sweep ended before it was killed"
            assert time.monotonic() < deadline, "no cell finished in time"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its pool worker, hard
        proc.wait()
    done = len(list(cells_dir.glob("*.json")))
    assert 2 <= done < 6
    cells = [Cell({"x": x}, {"x": x, "seed": 5, "sleep": 0.4}) for x in range(6)]
    resumed = run_cells(cells, cellfns.slow_square, cells_dir, InlineExecutor())
    assert resumed.skipped == done and resumed.ran == 6 - done and resumed.complete
    fresh = run_cells(cells, cellfns.square, tmp_path / "fresh", InlineExecutor())
    assert results(resumed) == results(fresh)


# --------------------------------------------------------------------------- ray


@needs_ray
def test_ray_runs_cells_like_the_pool(ray_local, tmp_path):
    cells = grid(3)
    ex = make_executor("ray")
    assert isinstance(ex, executors.RayExecutor) and ex.slots == 1
    out = run_cells(cells, cellfns.square, tmp_path / "ray", ex)
    ex.close()
    assert ray_local.is_initialized()  # not started by the executor: left running
    inline = run_cells(cells, cellfns.square, tmp_path / "inline", InlineExecutor())
    assert out.complete and results(out) == results(inline)
    assert len(list((tmp_path / "ray").glob("*.json"))) == 3


@needs_ray
def test_ray_retries_failures_and_lost_workers_then_resumes(ray_local, tmp_path):
    marks = str(tmp_path / "marks")
    cells = ([Cell({"x": 0}, {"x": 0, "die": True, "marker_dir": marks})]
             + [Cell({"x": x}, {"x": x, "marker_dir": marks}) for x in (1, 2)])
    errors = []
    ex = make_executor("ray")
    out = run_cells(cells, cellfns.die_once, tmp_path / "cells", ex, retries=1,
                    on_event=lambda k, c, i: k == "retry" and errors.append(i["error"]))
    assert out.complete and out.ran == 3 and out.attempts == {cells[0].id: 1}
    assert len(errors) == 1 and errors[0].startswith("worker lost:")

    flaky = grid(2, marker_dir=str(tmp_path / "flaky"), fail_times=1)
    out = run_cells(flaky, cellfns.flaky, tmp_path / "flaky-cells", ex, retries=0)
    assert len(out.failed) == 2 and "flaky failure 1" in out.failed[0][1]["error"]
    again = run_cells(flaky, cellfns.flaky, tmp_path / "flaky-cells", ex, retries=0)
    assert again.complete and again.ran == 2 and again.skipped == 0
    third = run_cells(flaky, cellfns.flaky, tmp_path / "flaky-cells", ex)
    assert third.skipped == 2 and third.ran == 0


class FakeRay:
    """Stands in for the ray module: records ``init`` calls, can refuse to connect."""

    def __init__(self, fail: bool = False) -> None:
        self.calls: list[dict] = []
        self.fail = fail
        self.up = False

    def is_initialized(self) -> bool:
        return self.up

    def init(self, **kwargs):
        self.calls.append(kwargs)
        if self.fail:
            raise ConnectionError("Could not find any running Ray instance.\nmore text")
        self.up = True

    def cluster_resources(self) -> dict:
        return {"CPU": 6.0}

    def remote(self, **options):
        self.remote_options = options
        return lambda fn: fn

    def shutdown(self) -> None:
        self.up = False


def test_ray_address_and_capacity(monkeypatch):
    fake = FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    ex = make_executor("ray", address="auto", threads=2)
    assert fake.calls == [{"include_dashboard": False, "log_to_driver": True,
                           "address": "auto"}]
    assert ex.slots == 3 and ex.cpus_per_cell == 2          # 6 CPUs / 2 per cell
    assert fake.remote_options == {"num_cpus": 2, "max_retries": 0}
    ex.close()
    assert not fake.up                                       # started here: shut down
    assert make_executor("ray", workers=5).slots == 5


def test_unreachable_ray_cluster_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", FakeRay(fail=True))
    with pytest.raises(UserError) as info:
        make_executor("ray", address="10.0.0.9:6379")
    message = str(info.value)
    assert message == ("cannot start or reach the Ray cluster at 10.0.0.9:6379: "
                       "ConnectionError: Could not find any running Ray instance.")


def test_cancelled_close_stops_running_cells(tmp_path):
    ex = LocalExecutor(workers=1)
    cell = Cell({"x": 3}, {"x": 3, "sleep": 60})
    handle = ex.submit(cellfns.slow_square, cell, str(tmp_path), 1)
    pool = ex._pool
    deadline = time.monotonic() + 30
    while not any(p.is_alive() for p in pool._processes.values()):
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(1.0)  # the cell is running now
    workers = list(pool._processes.values())
    started = time.monotonic()
    ex.close(cancel=True)
    assert time.monotonic() - started < 20
    gone = time.monotonic() + 5  # the OS reaps a stopped worker a moment later under load
    while any(p.is_alive() for p in workers) and time.monotonic() < gone:
        time.sleep(0.05)
    assert not any(p.is_alive() for p in workers)
    assert not (handle.done() and not handle.cancelled() and handle.exception() is None)
