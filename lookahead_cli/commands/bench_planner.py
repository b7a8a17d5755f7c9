"""``lookahead benchmark planner``."""

from __future__ import annotations

from ..errors import NotYetAvailable
from .common import DebugOpt, JsonOpt, session_from


def planner(json_out: JsonOpt = False, debug: DebugOpt = False) -> None:
    """Not built yet."""
    session = session_from("benchmark-planner", json_out=json_out, debug=debug)
    with session.guard():
        raise NotYetAvailable("benchmark planner is not built yet")
