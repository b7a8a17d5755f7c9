"""Running one stage: the command's own Python function, called in this process.

Each command is called exactly as the CLI calls it (its typer function, with
``--config stage.yaml --run-dir DIR`` and its input flags), with ``--json`` and
``--debug`` so that its report goes to a buffer instead of stdout (the study's
``--json`` stays one object) and a user error comes back as an exception that the study
reports in one line, prefixed by the stage. Progress and logs stay on stderr. The torch
thread count is restored after each command (plan-eval sets its own).
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
import typer

from ..errors import UserError
from .stages import Stage


def _function(command: str) -> Callable[..., None]:
    from ..commands import benchmark, collect, fit_dynamics, generalize, plan_eval, train_policy

    return {
        "train-policy": train_policy.train_policy,
        "collect": collect.collect,
        "fit-dynamics": fit_dynamics.fit_dynamics,
        "plan-eval": plan_eval.plan_eval,
        "generalize": generalize.generalize,
        "benchmark cost": benchmark.cost,
    }[command]


def run_stage(stage: Stage, config_file: Path, inputs: dict[str, Path],
              resume: bool = False) -> None:
    """Run ``stage``'s command into ``stage.dir``.

    Args:
        stage: the stage.
        config_file: its ``stage.yaml``.
        inputs: the path given for each input, by the command's keyword (``dataset``).
        resume: continue an interrupted train-policy run from its last checkpoint.

    Raises:
        UserError: the command refused or failed (its message, prefixed by the stage).
        KeyboardInterrupt: Ctrl-C.
    """
    kwargs: dict[str, Any] = {"config": [config_file], "json_out": True, "debug": True,
                              **inputs}
    if stage.command == "train-policy" and resume:
        kwargs["resume"] = stage.dir
    else:
        kwargs["run_dir"] = stage.dir
    if stage.command in ("collect", "fit-dynamics"):
        kwargs["force"] = True  # the directory holds stage.yaml and stage.json
    buffer = io.StringIO()
    threads = torch.get_num_threads()  # plan-eval sets 1 for itself; later stages get theirs
    try:
        with contextlib.redirect_stdout(buffer):
            _function(stage.command)(**kwargs)
    except UserError as exc:
        raise UserError(f"{stage.id}: {exc}") from exc
    except typer.Exit as exc:
        code = getattr(exc, "exit_code", 1)
        if code == 130:
            raise KeyboardInterrupt from exc
        if code:
            raise UserError(f"{stage.id}: `lookahead {stage.command}` exited with code "
                            f"{code}; see {stage.dir}/report.md") from exc
    finally:
        torch.set_num_threads(threads)
