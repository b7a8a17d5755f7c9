"""Trivial, importable cell functions for the executor and runner tests.

They stand in for the real evaluation: module-level (picklable by reference), quick,
and steered by their config so that a test decides which cells fail and when.
"""

from __future__ import annotations

import os
import time
from pathlib import Path


def square(config: dict) -> dict:
    """``x**2`` (and a value derived from a seed, as an evaluation would compute)."""
    x = config["x"]
    return {"square": x * x, "mixed": (x * 7919 + config.get("seed", 0)) % 104729}


def fail_unless_allowed(config: dict) -> dict:
    """Raises unless ``<allow_dir>/<x>`` exists; otherwise :func:`square`."""
    if not (Path(config["allow_dir"]) / str(config["x"])).exists():
        raise RuntimeError(f"cell x={config['x']} is not allowed yet")
    return square(config)


def flaky(config: dict) -> dict:
    """Fails on the first ``fail_times`` calls of each cell (counted in marker files)."""
    marks = Path(config["marker_dir"])
    marks.mkdir(parents=True, exist_ok=True)
    count = len(list(marks.glob(f"{config['x']}.*")))
    if count < config.get("fail_times", 1):
        (marks / f"{config['x']}.{count}").write_text("")
        raise ValueError(f"flaky failure {count + 1} of x={config['x']}")
    return square(config)


def die_once(config: dict) -> dict:
    """Kills its own worker process the first time a cell runs (a lost worker)."""
    marker = Path(config["marker_dir"]) / f"died-{config['x']}"
    if config.get("die") and not marker.exists():
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text("")
        os._exit(3)
    return square(config)


def slow_square(config: dict) -> dict:
    """:func:`square` after ``sleep`` seconds (for the kill-and-resume test)."""
    time.sleep(config.get("sleep", 0.2))
    return square(config)


def bad_result(config: dict) -> object:
    """Returns something that is not a dict (the runner must report it)."""
    return [config["x"]]
