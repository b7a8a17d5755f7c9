"""The body both sweep commands share: resolve, plan the cells, run them, report."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import typer

from .. import registry
from ..commands.common import Session, err_console
from ..config import Resolved
from ..runs import RunDir, resolve_device
from .evaluate import evaluate_methods
from .progress import executor_for, run_sweep
from .runner import SweepOutcome
from .sources import EvalSweepConfig, Sources

#: Exit code when some cells failed (their errors are in the report and on stderr).
EXIT_CELLS_FAILED = 1


def run_eval_sweep(
    session: Session,
    model: type[EvalSweepConfig],
    flags: dict[str, Any],
    plan: Callable[[Any, Sources], Any],
    report: Callable[[Any, SweepOutcome, RunDir, Any, Sources], tuple[dict[str, Any], str]],
    tag: Callable[[Any, Sources, Any], str],
    init_kwargs: dict[str, Any] | None = None,
) -> None:
    """Run one evaluation sweep command inside ``session.guard()``.

    Args:
        session: the command's session.
        model: its config model.
        flags: its flags for :meth:`Session.resolve`.
        plan: ``plan(cfg, sources)`` -> an object with ``cells``.
        report: ``report(plan, outcome, run, cfg, sources)`` -> (report, Markdown).
        tag: ``tag(cfg, sources, plan)`` -> the default run directory's suffix.
        init_kwargs: extra ``ray.init`` arguments (tests).

    Raises:
        typer.Exit: 1 when cells failed after their retries, 130 when stopped by Ctrl-C.
    """
    resolved = session.resolve(model, flags=flags, load_plugins=False)
    cfg = resolved.config
    sources = Sources(cfg, resolve_device(cfg.device))
    grid = plan(cfg, sources)
    if cfg.sweep.executor == "local" and session.command == "benchmark-cost" and (
            cfg.sweep.workers is None or cfg.sweep.workers > 1):
        err_console.print("note: cells run side by side share CPUs; their timings are "
                          "slower than one at a time", highlight=False, markup=False)
    executor = executor_for(cfg.sweep, init_kwargs)
    try:
        run = session.open_run(Resolved(cfg), tag=tag(cfg, sources, grid))
    except BaseException:
        executor.close(cancel=True)
        raise
    run.add_plugin("sim", registry.find("simulator", sources.sim_name))
    if any("planner" in c.config for c in grid.cells):
        run.add_plugin("planner", registry.find("planner", cfg.planner.name))
    for prun in sources.policy_runs:
        run.add_plugin("policy", registry.find("policy", prun.policy_choice.name))
    for drun in sources.dynamics_runs:
        run.add_plugin("dynamics", registry.find("dynamics", drun.choice.name))
    sources.record_inputs(run)
    run.write_manifest("running")
    try:
        outcome = run_sweep(run, grid.cells, evaluate_methods, executor, cfg.sweep.retries,
                            err_console)
    except KeyboardInterrupt:
        run.write_manifest("interrupted")
        raise
    rep, markdown = report(grid, outcome, run, cfg, sources)
    status = "finished" if outcome.complete else ("interrupted" if outcome.stopped else "failed")
    session.finish(run, rep, markdown, status=status)
    if not outcome.complete:
        err_console.print(f"{len(outcome.records)} of {len(grid.cells)} cells finished; run "
                          f"the same command with --run-dir {run.path} to finish the rest "
                          "(finished cells are skipped)", highlight=False, markup=False,
                          soft_wrap=True)
        raise typer.Exit(code=130 if outcome.stopped else EXIT_CELLS_FAILED)
