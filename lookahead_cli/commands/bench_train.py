"""``lookahead benchmark train``."""

from __future__ import annotations

from ..errors import NotYetAvailable
from .common import DebugOpt, JsonOpt, session_from


def train(json_out: JsonOpt = False, debug: DebugOpt = False) -> None:
    """Not built yet."""
    session = session_from("benchmark-train", json_out=json_out, debug=debug)
    with session.guard():
        raise NotYetAvailable("benchmark train is not built yet")
