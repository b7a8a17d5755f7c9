"""Progress in a log file: plain lines instead of a redrawn bar (background runs)."""

from __future__ import annotations

import io

from rich.console import Console
from rich.progress import Progress, TextColumn

from lookahead_cli.console import LogProgress, progress_display


def _console(terminal: bool) -> tuple[Console, io.StringIO]:
    out = io.StringIO()
    return Console(file=out, force_terminal=terminal, width=200), out


def test_a_terminal_gets_a_rich_bar_and_a_log_gets_lines():
    term, _ = _console(True)
    log, _ = _console(False)
    bar = progress_display(TextColumn("x"), console=term)
    assert isinstance(bar, Progress) and not isinstance(bar, LogProgress)
    assert isinstance(progress_display(TextColumn("x"), console=log), LogProgress)


def test_log_lines_show_counts_percent_time_and_fields():
    console, out = _console(False)
    clock = [0.0]
    progress = LogProgress(console, every_s=0.0, get_time=lambda: clock[0])
    with progress:
        task = progress.add_task("collect transitions", total=200, val="-")
        clock[0] = 10.0
        progress.advance(task, 50)
        clock[0] = 20.0
        progress.update(task, advance=50, val="0.12")
    lines = out.getvalue().splitlines()
    # the time left appears once rich can estimate a speed (two samples)
    assert lines[0] == "collect transitions: 50/200 (25%), elapsed 0:10, val=-"
    assert lines[1].startswith("collect transitions: 100/200 (50%), elapsed 0:20, left ")
    assert lines[1].endswith(", val=0.12")
    assert lines[-1].endswith("val=0.12")  # the closing line


def test_log_lines_are_rate_limited_but_the_last_state_is_printed():
    console, out = _console(False)
    progress = LogProgress(console, every_s=3600.0, get_time=lambda: 5.0)
    with progress:
        task = progress.add_task("fit", total=None)
        for _ in range(100):
            progress.advance(task)
    lines = out.getvalue().splitlines()
    assert lines == ["fit: 1, elapsed 0:00", "fit: 100, elapsed 0:00"]
