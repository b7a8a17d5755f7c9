"""Running one stage of a study: the stage's library function, in this process.

Each stage is called as its command calls it (:mod:`lookahead_cli.stages`), with
``stage.yaml`` as its config file, its input artifacts as flags and its directory as
the run directory; its report stays in the run directory (the study's ``--json`` stays
one object). A user error comes back prefixed by the stage. Progress and logs stay on
stderr. The torch thread count is restored after each stage (plan-eval sets its own).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch

from ..errors import UserError
from ..stages import collect, fit, plan_eval, sweep, train
from ..stages.base import EXIT_INTERRUPTED, Layers, StageReport
from .stages import Stage

#: ``run(layers, stage, resume)`` of each command a study runs.
RUNNERS: dict[str, Callable[[Layers, Stage, bool], StageReport]] = {
    "train-policy": lambda layers, stage, resume: train.train_policy(
        train.resolve(layers, stage.dir if resume else None),
        run_dir=None if resume else stage.dir, resume=stage.dir if resume else None),
    # force: the directory already holds stage.yaml and stage.json
    "collect": lambda layers, stage, _resume: collect.collect(collect.resolve(layers),
                                                              stage.dir, force=True),
    "fit-dynamics": lambda layers, stage, _resume: fit.fit_dynamics(
        fit.resolve(layers), stage.dir, force=True),
    "plan-eval": lambda layers, stage, _resume: plan_eval.plan_eval(
        plan_eval.resolve(layers), stage.dir),
    "generalize": lambda layers, stage, _resume: sweep.generalize(
        sweep.resolve_generalize(layers), stage.dir),
    "benchmark cost": lambda layers, stage, _resume: sweep.cost(sweep.resolve_cost(layers),
                                                                stage.dir),
}


def run_stage(stage: Stage, config_file: Path, inputs: dict[str, Path],
              resume: bool = False) -> StageReport:
    """Run ``stage`` into ``stage.dir``.

    Args:
        stage: the stage.
        config_file: its ``stage.yaml``.
        inputs: the path given for each input, by its config field (``dataset``).
        resume: continue an interrupted train-policy run from its last checkpoint.

    Raises:
        UserError: the stage refused or failed (its message, prefixed by the stage).
        KeyboardInterrupt: Ctrl-C.
    """
    layers = Layers(config=[config_file],
                    flags={key: str(path) for key, path in inputs.items()})
    threads = torch.get_num_threads()  # plan-eval sets 1 for itself; later stages get theirs
    try:
        report = RUNNERS[stage.command](layers, stage, resume)
    except UserError as exc:
        raise UserError(f"{stage.id}: {exc}") from exc
    finally:
        torch.set_num_threads(threads)
    if report.exit_code == EXIT_INTERRUPTED:
        raise KeyboardInterrupt
    if report.exit_code:
        raise UserError(f"{stage.id}: `lookahead {stage.command}` ended with code "
                        f"{report.exit_code}; see {stage.dir}/report.md")
    return report
