"""The sweep options every grid command shares: executor, workers, address, retries.

:class:`SweepOptions` is the typed config section (``sweep:`` in a YAML config,
``--set sweep.retries=3``); the ``*Opt`` annotations are the matching command-line flags.
None of these options changes a cell's result, so none of them is part of a cell id.
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional

import typer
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
    threads: Optional[int] = Field(
        None, ge=1, description="Torch threads per cell (default: the CPUs shared out over "
        "the workers; ray: 1, and Ray reserves that many CPUs per cell).",
    )


#: Shown under every grid flag's help.
GRID_HELP = f"Grid: {GRID_FORMS}."

ExecutorOpt = Annotated[
    Optional[str],
    typer.Option("--executor", help="local (process pool, default) or ray.",
                 show_default=False),
]
WorkersOpt = Annotated[
    Optional[int],
    typer.Option("--workers", help="Worker processes of the local pool (0: in this process) "
                 "or Ray cells in flight (default: CPU count / cluster CPUs).",
                 show_default=False),
]
AddressOpt = Annotated[
    Optional[str],
    typer.Option("--address", help="Ray cluster: auto or HOST:PORT (default: start a local "
                 "Ray instance).", show_default=False),
]
RetriesOpt = Annotated[
    Optional[int],
    typer.Option("--retries", help="Extra attempts for a failed cell (default: 1).",
                 show_default=False),
]


def sweep_flags(executor: str | None, workers: int | None, address: str | None,
                retries: int | None) -> dict[str, object]:
    """The sweep flags as ``resolve()`` flags (``None``: not given)."""
    return {"sweep.executor": executor, "sweep.workers": workers, "sweep.address": address,
            "sweep.retries": retries}

HorizonGridOpt = Annotated[
    Optional[str],
    typer.Option("--horizon", help=f"H values (default: 1,2,5). {GRID_HELP}",
                 show_default=False),
]
TrajectoriesGridOpt = Annotated[
    Optional[str],
    typer.Option("--trajectories", help=f"N values (default: 256,1024). {GRID_HELP}",
                 show_default=False),
]
ElitesGridOpt = Annotated[
    Optional[str],
    typer.Option("--elites", help=f"E values (default: 2); settings with E > N are left out. "
                 f"{GRID_HELP}", show_default=False),
]
TimingStepsOpt = Annotated[
    Optional[int],
    typer.Option("--timing-steps", help="Control steps timed per cell with one environment "
                 "(default: 50).", show_default=False),
]
