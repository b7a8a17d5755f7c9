"""The sweep options every grid command shares: executor, workers, address, retries.

:class:`SweepOptions` is the typed config section (``sweep:`` in a YAML config,
``--set sweep.retries=3``); :mod:`lookahead_cli.commands.sweep_flags` makes the matching
command-line flags from these fields.
None of these options changes a cell's result, so none of them is part of a cell id.
"""

from __future__ import annotations

from typing import Literal, Optional

from pydantic import Field

from ..config import Options
from .grid import GRID_FORMS


class SweepOptions(Options):
    """Where and how the cells of a grid run."""

    executor: Literal["local", "ray"] = Field(
        "local", description="local: a process pool on this machine; ray: one Ray task per "
        "cell on a local Ray instance or a cluster (pip install lookahead[ray]).",
    )
    workers: Optional[int] = Field(
        None, ge=0, description="local: worker processes (0 runs the cells in this process; "
        "default: the CPU count). ray: cells in flight (default: the cluster's CPUs).",
    )
    address: Optional[str] = Field(
        None, description="ray: auto joins this machine's cluster, HOST:PORT a given one; "
        "unset starts a local Ray instance.",
    )
    retries: int = Field(1, ge=0, description="Extra attempts for a cell that fails.")
    torch_threads: Optional[int] = Field(
        None, ge=1, description="Torch threads per cell (default: the CPUs shared out over "
        "the workers; ray: 1, and Ray reserves that many CPUs per cell).",
    )


#: Shown under every grid flag's help.
GRID_HELP = f"Grid: {GRID_FORMS}."
