"""The sweep stages, ``generalize`` and ``benchmark cost``: plan the cells, run them,
report.

Each cell is the evaluation plan-eval runs
(:func:`lookahead_cli.sweeps.evaluate.evaluate_methods`) on an executor of
:mod:`lookahead_cli.sweeps.executors`; a cell's result file makes the sweep resumable.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import registry
from ..config import Resolved
from ..console import err_console
from ..runs import RunDir, resolve_device
from ..sweeps import cost as sweep_cost
from ..sweeps import generalize as sweep_generalize
from ..sweeps.evaluate import evaluate_methods
from ..sweeps.progress import executor_for, run_sweep
from ..sweeps.runner import SweepOutcome
from ..sweeps.sources import EvalSweepConfig, Sources
from .base import EXIT_INTERRUPTED, Layers, StageReport, finish_run, open_run

#: Exit code when some cells failed (their errors are in the report and on stderr).
EXIT_CELLS_FAILED = 1


def run_eval_sweep(
    command: str,
    cfg: EvalSweepConfig,
    plan: Callable[[Any, Sources], Any],
    report: Callable[[Any, SweepOutcome, RunDir, Any, Sources], tuple[dict[str, Any], str]],
    tag: Callable[[Any, Sources, Any], str],
    run_dir: Path | None = None,
) -> StageReport:
    """Run one evaluation sweep.

    Args:
        command: its name (the manifest's, the default run directory's).
        cfg: its config.
        plan: ``plan(cfg, sources)`` -> an object with ``cells``.
        report: ``report(plan, outcome, run, cfg, sources)`` -> (report, Markdown).
        tag: ``tag(cfg, sources, plan)`` -> the default run directory's suffix.
        run_dir: where it writes; the same directory skips the finished cells.

    Returns:
        the report; ``exit_code`` 1 when cells failed after their retries, 130 when
        stopped by Ctrl-C.
    """
    sources = Sources(cfg, resolve_device(cfg.device))
    grid = plan(cfg, sources)
    if cfg.sweep.executor == "local" and command == "benchmark-cost" and (
            cfg.sweep.workers is None or cfg.sweep.workers > 1):
        err_console.print("note: cells run side by side share CPUs; their timings are "
                          "slower than one at a time", highlight=False, markup=False)
    executor = executor_for(cfg.sweep)
    try:
        run = open_run(command, Resolved(cfg), run_dir, tag=tag(cfg, sources, grid))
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
    code = 0
    if not outcome.complete:
        err_console.print(f"{len(outcome.records)} of {len(grid.cells)} cells finished; run "
                          f"the same command with --run-dir {run.path} to finish the rest "
                          "(finished cells are skipped)", highlight=False, markup=False,
                          soft_wrap=True)
        code = EXIT_INTERRUPTED if outcome.stopped else EXIT_CELLS_FAILED
    return finish_run(run, rep, markdown, status=status, exit_code=code)


def resolve_generalize(layers: Layers) -> sweep_generalize.GeneralizeConfig:
    """generalize's config from its sources (plugins not loaded yet).

    Raises:
        UserError: a file, path or value that fails.
    """
    return layers.resolve(sweep_generalize.GeneralizeConfig, load_plugins=False).config


def resolve_cost(layers: Layers) -> sweep_cost.CostConfig:
    """benchmark cost's config from its sources (plugins not loaded yet).

    Raises:
        UserError: a file, path or value that fails.
    """
    return layers.resolve(sweep_cost.CostConfig, load_plugins=False).config


def generalize(cfg: sweep_generalize.GeneralizeConfig,
               run_dir: Path | None = None) -> StageReport:
    """PPO against PPO-MPC as the object changes: a density, size or object sweep."""

    def tag(cfg: Any, sources: Sources, gplan: Any) -> str:
        if gplan.swept == "object":
            return "objects"
        return f"{sources.objects[0]}-{gplan.swept}"

    return run_eval_sweep("generalize", cfg, sweep_generalize.plan, sweep_generalize.report,
                          tag, run_dir)


def cost(cfg: sweep_cost.CostConfig, run_dir: Path | None = None) -> StageReport:
    """Seconds per step and runtime per success of PPO and PPO-MPC over (H, N, E)."""
    return run_eval_sweep("benchmark-cost", cfg, sweep_cost.plan, sweep_cost.report,
                          lambda cfg, sources, cplan: "-".join(map(str, sources.objects)),
                          run_dir)
