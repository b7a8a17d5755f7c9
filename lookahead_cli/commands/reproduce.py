"""``lookahead reproduce``: the flags of :func:`lookahead_cli.reproduce.study.reproduce`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..reproduce.study import reproduce as study
from ..stages.base import StageReport
from .common import (
    Session,
    command,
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
StudySeedOpt = Annotated[Optional[int], typer.Option(
    "--seed", help="Seed of every stage (default: the profile's).", show_default=False)]
StudyDeviceOpt = Annotated[Optional[str], typer.Option(
    "--device", help="auto, cpu or cuda for every stage (default: the profile's).",
    show_default=False)]
DryRunOpt = Annotated[bool, typer.Option(
    "--dry-run", help="Say which stages would run or be skipped, and why; run nothing.")]


@command("reproduce", replace={"run_dir": StudyDirOpt, "seed": StudySeedOpt,
                               "device": StudyDeviceOpt})
def reproduce(
    session: Session,
    profile: ProfileOpt = None,
    objects: ObjectsOpt = None,
    actuations: ActuationsOpt = None,
    ship: ShipOpt = False,
    ship_to: ShipToOpt = None,
    dry_run: DryRunOpt = False,
) -> StageReport:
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
    layers = session.layers({"objects": objects, "actuations": actuations})
    return study(layers, profile=profile, run_dir=session.run_dir, dry_run=dry_run,
                 ship_to=ship_to, ship_runs=ship)
