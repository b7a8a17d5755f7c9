"""``lookahead reproduce``: the whole study, stage by stage, and its report."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from ..errors import UserError
from ..reproduce import plan as study_plan
from ..reproduce import report as study_report
from ..reproduce.profile import StudyProfile, profile_path
from ..reproduce.runner import StageResult, StudyRunner
from .common import (
    ConfigOpt,
    DebugOpt,
    DeviceOpt,
    JsonOpt,
    SeedOpt,
    SetOpt,
    err_console,
    session_from,
)

ProfileOpt = Annotated[Optional[str], typer.Option(
    "--profile", help="tiny, cpu or paper (examples/profiles/NAME.yaml), or a YAML file "
    "(default: cpu).", show_default=False)]
ObjectsOpt = Annotated[Optional[str], typer.Option(
    "--objects", help="Objects, e.g. cube,egg,parallelepiped (default: the profile's).",
    show_default=False)]
ActuationsOpt = Annotated[Optional[str], typer.Option(
    "--actuations", help="Actuations, full, under or full,under (default: the profile's).",
    show_default=False)]
ShipOpt = Annotated[bool, typer.Option(
    "--ship", help="At the end, export each object's policy and dynamics runs to the "
    "shipped artifacts (<root>/<object>-<actuation>/).")]
ShipToOpt = Annotated[Optional[Path], typer.Option(
    "--ship-to", help="Root for --ship (default: $LOOKAHEAD_PRETRAINED, else "
    "examples/pretrained).", show_default=False)]
StudyDirOpt = Annotated[Optional[Path], typer.Option(
    "--run-dir", help="The study directory; the same one resumes the study (default: "
    "runs/reproduce/<profile name>).", show_default=False)]
DryRunOpt = Annotated[bool, typer.Option(
    "--dry-run", help="Say which stages would run or be skipped, and why; run nothing.")]


def _command_line(profile: str, objects: str | None, actuations: str | None, root: Path,
                  config: list[Path] | None, set_: list[str] | None, seed: int | None,
                  ship: bool) -> str:
    parts = ["lookahead", "reproduce", "--profile", profile]
    parts += ["--objects", objects] if objects else []
    parts += ["--actuations", actuations] if actuations else []
    for path in config or []:
        parts += ["--config", str(path)]
    for item in set_ or []:
        parts += ["--set", item]
    parts += ["--seed", str(seed)] if seed is not None else []
    parts += ["--run-dir", str(root)] + (["--ship"] if ship else [])
    return shlex.join(parts)


def _ship(stages: list[Any], results: list[StageResult], to: Path | None) -> list[dict]:
    from ..artifacts_ship import ship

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


def reproduce(
    profile: ProfileOpt = None,
    objects: ObjectsOpt = None,
    actuations: ActuationsOpt = None,
    ship: ShipOpt = False,
    ship_to: ShipToOpt = None,
    dry_run: DryRunOpt = False,
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: StudyDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, json_out: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Run the whole study: train-policy, collect, fit-dynamics, plan-eval, generalize and
    benchmark cost for each object and actuation, then write the study report.

    Each stage runs into <run-dir>/<object>-<actuation>/<stage>/ and records a
    fingerprint (its resolved config and the sha256 of its inputs) in stage.json. Run
    the same command again to resume: a stage whose fingerprint is unchanged and whose
    outputs exist is skipped; a changed stage runs again, and so does every stage after
    it. The profile sets every budget (examples/profiles/); --set FIELD=VALUE changes one
    (e.g. --set fit.epochs=5). Writes report.md and report.json (every table with the
    paper's figures beside ours and the command of each) into the run directory.
    """
    session = session_from("reproduce", config=config, set_=set_, run_dir=run_dir, seed=seed,
                           device=device, json_out=json_out, debug=debug)
    with session.guard():
        name = profile or "cpu"
        session.config = [profile_path(name), *(config or [])]
        resolved = session.resolve(StudyProfile, flags={"objects": objects,
                                                        "actuations": actuations},
                                   load_plugins=False)
        cfg: StudyProfile = resolved.config
        root = Path(run_dir) if run_dir is not None else Path("runs") / "reproduce" / cfg.name
        if cfg.warning:
            err_console.print(f"warning: {cfg.warning}", highlight=False, markup=False,
                              soft_wrap=True)
        stages = study_plan.plan_study(cfg, root)
        runner = StudyRunner(stages, root, err_console, dry_run=dry_run)
        runner.check()
        if dry_run:
            results = runner.run()
            session.finish(None, {"study_dir": str(root), "stages": [
                r.to_dict() for r in results]}, _dry_markdown(results))
            return
        session.run_dir = root
        run = session.open_run(resolved, tag=cfg.name)
        command = _command_line(name, objects, actuations, root, config, set_, seed, ship)
        run.note(study_command=command, profile_file=str(session.config[0]))
        try:
            results = runner.run()
            shipped = _ship(stages, results, ship_to) if ship else []
        except UserError:
            run.write_manifest("failed")
            raise
        except BaseException:
            run.write_manifest("interrupted")
            err_console.print(f"stopped; run `{command}` again to continue (finished "
                              "stages are skipped)", highlight=False, markup=False,
                              soft_wrap=True)
            raise
        rep, markdown = study_report.build(results, root, cfg.model_dump(mode="json"),
                                           command)
        if shipped:
            rep["shipped"] = shipped
        session.finish(run, rep, markdown)
