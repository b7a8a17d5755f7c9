"""The sweep loop with trivial cell functions: ids, result files, resume, retries."""

from __future__ import annotations

import json

import pytest

from lookahead_cli.errors import UserError
from lookahead_cli.sweeps.cells import Cell, cell_id, load_result, result_path
from lookahead_cli.sweeps.executors import InlineExecutor, LocalExecutor
from lookahead_cli.sweeps.runner import run_cells
from tests.sweeps import cellfns


def grid(n: int, **extra) -> list[Cell]:
    return [Cell({"x": x}, {"x": x, "seed": 3, **extra}) for x in range(n)]


def results(outcome) -> dict:
    return {cid: rec["result"] for cid, rec in outcome.records.items()}


def test_cell_id_is_a_hash_of_the_resolved_config():
    a = Cell({"density": 2.0}, {"sim": {"density": 2.0, "object": "cube"}, "seed": 0})
    b = Cell({"density": 2.0}, {"seed": 0, "sim": {"object": "cube", "density": 2.0}})
    c = Cell({"density": 2.0}, {"sim": {"density": 2.0, "object": "cube"}, "seed": 1})
    assert a.id == b.id                      # key order does not matter
    assert a.id != c.id                      # any value does
    assert len(a.id) == 16 and int(a.id, 16) >= 0
    assert a.id == cell_id({"params": a.params, "config": a.config})
    assert "density=2" in a.label() and a.id in a.label()
    with pytest.raises(ValueError):
        cell_id({"x": float("nan")})


def test_inline_run_writes_one_file_per_cell(tmp_path):
    cells = grid(4)
    out = run_cells(cells, cellfns.square, tmp_path / "cells", InlineExecutor())
    assert out.complete and out.ran == 4 and out.skipped == 0
    assert [rec["params"]["x"] for rec in out.records.values()] == [0, 1, 2, 3]
    for cell in cells:
        record = json.loads(result_path(tmp_path / "cells", cell.id).read_text())
        assert record["id"] == cell.id and record["config"] == cell.config
        assert record["result"]["square"] == cell.config["x"] ** 2
    assert not list((tmp_path / "cells").glob("*.tmp"))


def test_resume_skips_finished_cells_and_gives_identical_results(tmp_path):
    allow = tmp_path / "allow"
    allow.mkdir()
    for x in (0, 2, 4):
        (allow / str(x)).write_text("")
    cells = grid(6, allow_dir=str(allow))
    events = []
    first = run_cells(cells, cellfns.fail_unless_allowed, tmp_path / "cells", InlineExecutor(),
                      retries=0, on_event=lambda k, c, i: events.append((k, c and c.id)))
    assert first.ran == 3 and first.skipped == 0 and len(first.failed) == 3
    assert {c.config["x"] for c, _ in first.failed} == {1, 3, 5}
    assert all("not allowed yet" in f["error"] for _, f in first.failed)
    assert sum(k == "failed" for k, _ in events) == 3
    # the failures left error files, never result files
    for cell, _ in first.failed:
        assert load_result(tmp_path / "cells", cell) is None
        assert (tmp_path / "cells" / f"{cell.id}.error.json").exists()

    for x in (1, 3, 5):
        (allow / str(x)).write_text("")
    second = run_cells(cells, cellfns.fail_unless_allowed, tmp_path / "cells", InlineExecutor())
    assert second.complete and second.skipped == 3 and second.ran == 3
    assert not list((tmp_path / "cells").glob("*.error.json"))

    fresh = run_cells(cells, cellfns.fail_unless_allowed, tmp_path / "fresh", InlineExecutor())
    assert results(second) == results(fresh)
    assert list(second.records) == [c.id for c in cells]

    third = run_cells(cells, cellfns.fail_unless_allowed, tmp_path / "cells", InlineExecutor())
    assert third.skipped == 6 and third.ran == 0 and results(third) == results(fresh)


def test_a_changed_config_is_a_new_cell_and_a_corrupt_file_reruns(tmp_path):
    cells = grid(2)
    run_cells(cells, cellfns.square, tmp_path / "cells", InlineExecutor())
    changed = grid(2, seed_offset=1)
    out = run_cells(changed, cellfns.square, tmp_path / "cells", InlineExecutor())
    assert out.skipped == 0 and out.ran == 2
    result_path(tmp_path / "cells", cells[0].id).write_text('{"id": "cut off')
    out = run_cells(cells, cellfns.square, tmp_path / "cells", InlineExecutor())
    assert out.skipped == 1 and out.ran == 1
    assert load_result(tmp_path / "cells", cells[0]) is not None


def test_retry_until_success_while_the_others_go_on(tmp_path):
    cells = grid(3, marker_dir=str(tmp_path / "marks"), fail_times=2)
    events = []
    out = run_cells(cells, cellfns.flaky, tmp_path / "cells", InlineExecutor(), retries=2,
                    on_event=lambda k, c, i: events.append((k, c and c.config["x"], i)))
    assert out.complete and out.ran == 3
    assert out.attempts == {c.id: 2 for c in cells}
    retries = [e for e in events if e[0] == "retry"]
    assert len(retries) == 6
    assert "flaky failure 1 of x=0" in retries[0][2]["error"]
    # every cell's first attempt ran before any retry: the others went on
    starts = [(x, i["attempt"]) for k, x, i in events if k == "started"]
    assert starts[:3] == [(0, 1), (1, 1), (2, 1)]
    assert all(rec["attempt"] == 3 for rec in out.records.values())


def test_retry_limit_reports_the_error(tmp_path):
    cells = grid(2, marker_dir=str(tmp_path / "marks"), fail_times=5)
    out = run_cells(cells, cellfns.flaky, tmp_path / "cells", InlineExecutor(), retries=1)
    assert out.ran == 0 and len(out.failed) == 2 and not out.complete
    assert out.failed[0][1]["error"] == "ValueError: flaky failure 2 of x=0"
    summary = out.summary(2)
    assert summary["failed"][0]["attempts"] == 2 and summary["finished"] == 0
    error = json.loads((tmp_path / "cells" / f"{cells[0].id}.error.json").read_text())
    assert "Traceback" in error["traceback"] and error["attempt"] == 2


def test_a_result_that_is_not_a_dict_fails_the_cell(tmp_path):
    out = run_cells(grid(1), cellfns.bad_result, tmp_path / "cells", InlineExecutor(),
                    retries=0)
    assert "must return a dict" in out.failed[0][1]["error"]


def test_bad_arguments(tmp_path):
    with pytest.raises(UserError, match="--retries -1"):
        run_cells(grid(1), cellfns.square, tmp_path, InlineExecutor(), retries=-1)
    twice = [Cell({"x": 1}, {"x": 1}), Cell({"x": 1}, {"x": 1})]
    with pytest.raises(UserError, match="same cell twice"):
        run_cells(twice, cellfns.square, tmp_path, InlineExecutor())


def test_stop_waits_for_cells_in_flight_and_resumes(tmp_path):
    cells = grid(5)
    seen = []

    def on_event(kind, cell, info):
        seen.append(kind)

    out = run_cells(cells, cellfns.square, tmp_path / "cells", InlineExecutor(),
                    on_event=on_event, should_stop=lambda: seen.count("finished") >= 2)
    assert out.stopped and out.ran == 2 and not out.complete
    again = run_cells(cells, cellfns.square, tmp_path / "cells", InlineExecutor())
    assert again.skipped == 2 and again.ran == 3


def test_local_pool_survives_a_killed_worker(tmp_path):
    cells = [Cell({"x": x}, {"x": x, "die": x == 1, "marker_dir": str(tmp_path / "m")})
             for x in range(3)]
    retries = []
    with LocalExecutor(workers=1) as ex:
        out = run_cells(cells, cellfns.die_once, tmp_path / "cells", ex, retries=1,
                        on_event=lambda k, c, i: k == "retry" and retries.append(i["error"]))
    assert out.complete and out.ran == 3
    assert out.attempts == {cells[1].id: 1}
    assert len(retries) == 1 and retries[0].startswith("worker lost: BrokenProcessPool")
    assert not (tmp_path / "cells" / f"{cells[1].id}.error.json").exists()  # retry finished
    assert {rec["pid"] for rec in out.records.values()} != {None}
