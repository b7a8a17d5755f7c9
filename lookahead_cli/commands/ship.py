"""``python -m lookahead_cli.commands.ship POLICY_RUN DYNAMICS_RUN [--to ROOT]``: export two
runs to the shipped artifacts (:func:`lookahead_cli.artifacts_ship.ship`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..artifacts_ship import ship
from .common import Session


def main(
    policy_run: Annotated[Path, typer.Argument(help="train-policy run directory.",
                                               show_default=False)],
    dynamics_run: Annotated[Path, typer.Argument(help="fit-dynamics run directory.",
                                                 show_default=False)],
    to: Annotated[Optional[Path], typer.Option(
        "--to", help="Root of the shipped artifacts (default: $LOOKAHEAD_PRETRAINED, else "
        "examples/pretrained).", show_default=False)] = None,
) -> None:
    """Export a policy run and a dynamics run to ROOT/<object>-<actuation>/ (JSON report)."""
    session = Session(command="ship", json_out=True)
    with session.guard():
        session.finish(None, ship(policy_run, dynamics_run, to))


if __name__ == "__main__":  # pragma: no cover - exercised through the shell
    typer.run(main)
