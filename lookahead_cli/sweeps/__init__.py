"""Sweeps: grids of cells, resumable, on a process pool or a Ray cluster.

* :mod:`.grid`: the grid syntax of the command line (``0.5..32``, ``0.8..1.2:5``, ``A,B``);
* :mod:`.cells`: a cell, its id (a hash of its resolved config) and its result file;
* :mod:`.executors`: this process, a local process pool, Ray;
* :mod:`.runner`: the sweep loop (skip finished cells, retry failed ones);
* :mod:`.progress`: the same loop as a command runs it (progress bar, Ctrl-C);
* :mod:`.evaluate`, :mod:`.tables`: the generalize and cost cells and their reports.
"""

from .cells import Cell, cell_id
from .grid import GRID_FORMS, parse_grid, parse_names
from .runner import SweepOutcome, run_cells

__all__ = ["GRID_FORMS", "Cell", "SweepOutcome", "cell_id", "parse_grid", "parse_names",
           "run_cells"]
