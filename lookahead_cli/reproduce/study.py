"""The reproduce stage: the whole study, stage by stage, and its report."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any

from ..artifacts_ship import ship
from ..config import Resolved
from ..console import err_console
from ..errors import UserError
from ..stages.base import Layers, StageReport, finish_run, open_run
from . import plan as study_plan
from . import report as study_report
from .profile import StudyProfile, profile_path
from .runner import StageResult, StudyRunner

COMMAND = "reproduce"


def command_line(profile: str, layers: Layers, root: Path, ship: bool) -> str:
    """The ``lookahead reproduce`` command line that runs (and resumes) this study."""
    objects, actuations = layers.flags.get("objects"), layers.flags.get("actuations")
    seed = layers.flags.get("seed")
    parts = ["lookahead", "reproduce", "--profile", profile]
    parts += ["--objects", objects] if objects else []
    parts += ["--actuations", actuations] if actuations else []
    for path in layers.config:
        parts += ["--config", str(path)]
    for item in layers.sets:
        parts += ["--set", item]
    parts += ["--seed", str(seed)] if seed is not None else []
    parts += ["--run-dir", str(root)] + (["--ship"] if ship else [])
    return shlex.join(parts)


def _ship(stages: list[Any], results: list[StageResult], to: Path | None) -> list[dict]:
    done = {r.stage.id for r in results if r.action in ("ran", "resumed", "skipped")}
    shipped = []
    for stage in stages:
        if stage.command != "train-policy" or stage.id not in done:
            continue
        fit_id = stage.id.replace("/train-policy", "/fit-dynamics")
        fit = next((s for s in stages if s.id == fit_id), None)
        if fit is None or fit_id not in done:
            continue
        out = ship(stage.dir, fit.dir, to)
        err_console.print(f"shipped {stage.id.split('/')[0]} to {out['dir']} "
                          f"({out['size_bytes'] / 2**20:.2f} MiB)", highlight=False)
        shipped.append(out)
    return shipped


def _dry_markdown(results: list[StageResult]) -> str:
    lines = ["# reproduce --dry-run", "", "| Stage | Would | Why |", "|---|---|---|"]
    lines += [f"| {r.stage.id} | {r.action} | {r.reason} |" for r in results]
    lines += ["", "Commands, in order:", ""]
    lines += [f"    {r.stage.command_line()}" for r in results]
    return "\n".join(lines) + "\n"


def reproduce(layers: Layers, profile: str | None = None, run_dir: Path | None = None,
              dry_run: bool = False, ship_to: Path | None = None,
              ship_runs: bool = False) -> StageReport:
    """Run the whole study (or, with ``dry_run``, say what would run) and its report.

    Args:
        layers: the study profile's sources above the profile file itself.
        profile: tiny, cpu or paper (``examples/profiles/NAME.yaml``) or a YAML file.
        run_dir: the study directory (default: ``runs/reproduce/<profile name>``).
        dry_run: decide and report only; run nothing.
        ship_to: root for ``ship_runs`` (default: the shipped artifacts' root).
        ship_runs: at the end, export each object's policy and dynamics runs.

    Raises:
        UserError: a profile or stage that fails (prefixed by the stage).
        KeyboardInterrupt: Ctrl-C (finished stages stay done).
    """
    name = profile or "cpu"
    profile_file = profile_path(name)
    cfg: StudyProfile = layers.under(profile_file).resolve(StudyProfile,
                                                           load_plugins=False).config
    root = Path(run_dir) if run_dir is not None else Path("runs") / "reproduce" / cfg.name
    if cfg.warning:
        err_console.print(f"warning: {cfg.warning}", highlight=False, markup=False,
                          soft_wrap=True)
    stages = study_plan.plan_study(cfg, root)
    runner = StudyRunner(stages, root, err_console, dry_run=dry_run)
    runner.check()
    if dry_run:
        results = runner.run()
        return finish_run(None, {"study_dir": str(root), "stages": [
            r.to_dict() for r in results]}, _dry_markdown(results))
    run = open_run(COMMAND, Resolved(cfg), root, tag=cfg.name)
    command = command_line(name, layers, root, ship_runs)
    run.note(study_command=command, profile_file=str(profile_file))
    try:
        results = runner.run()
        shipped = _ship(stages, results, ship_to) if ship_runs else []
    except UserError:
        run.write_manifest("failed")
        raise
    except BaseException:
        run.write_manifest("interrupted")
        err_console.print(f"stopped; run `{command}` again to continue (finished "
                          "stages are skipped)", highlight=False, markup=False,
                          soft_wrap=True)
        raise
    rep, markdown = study_report.build(results, root, cfg.model_dump(mode="json"), command)
    if shipped:
        rep["shipped"] = shipped
    return finish_run(run, rep, markdown)
