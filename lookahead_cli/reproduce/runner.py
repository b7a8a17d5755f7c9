"""The study loop: each stage in order, skipped when its fingerprint is unchanged."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console

from ..errors import UserError
from ..stages.train import RESUMABLE_CHANGES
from . import stages as st
from .execute import run_stage


@dataclass
class StageResult:
    """What happened to one stage in this invocation.

    Attributes:
        stage: the stage.
        action: ``skipped``, ``ran``, ``resumed`` (or, in a dry run, ``would run``,
            ``would resume``, ``waits`` when an input does not exist yet).
        reason: why it ran (``not run yet``, ``config fit.epochs``, ...).
        fingerprint: its fingerprint (``None`` when its inputs are not there yet).
        seconds: wall-clock time of the run (0 when skipped).
    """

    stage: st.Stage
    action: str
    reason: str = ""
    fingerprint: str | None = None
    seconds: float = 0.0
    state: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.stage.id, "command": self.stage.command, "action": self.action,
                "reason": self.reason, "fingerprint": self.fingerprint,
                "seconds": self.seconds, "run_dir": str(self.stage.dir),
                "command_line": self.stage.command_line()}


def _manifest_status(path: Path) -> str | None:
    try:
        return json.loads((path / "manifest.json").read_text()).get("status")
    except (OSError, json.JSONDecodeError, AttributeError):
        return None


def _can_resume(stage: st.Stage) -> bool:
    if stage.command == "train-policy":
        ckpts = stage.dir / "checkpoints"
        return (ckpts / "last").is_dir() or any(ckpts.glob("step_*"))
    return stage.resumable and (stage.dir / "config.yaml").exists()


def _extends_training(stage: st.Stage, old: dict[str, Any], resolved: dict[str, Any]) -> bool:
    """A train-policy stage whose only change is more steps (or settings a resumed run
    may change) continues from its checkpoint instead of starting again."""
    if stage.command != "train-policy" or not _can_resume(stage):
        return False
    paths = st.diff_paths(old.get("config") or {}, resolved)
    if not paths or any(p.split(".")[0] not in RESUMABLE_CHANGES for p in paths):
        return False
    return int(resolved.get("steps", 0)) >= int((old.get("config") or {}).get("steps", 0))


class StudyRunner:
    """Runs (or, with ``dry_run``, plans) the stages of one study.

    Args:
        stages: the stages in order.
        root: the study directory (holds ``hashes.json``).
        console: where progress goes (stderr).
        dry_run: decide and report only; run nothing.
    """

    def __init__(self, stages: list[st.Stage], root: Path, console: Console,
                 dry_run: bool = False) -> None:
        self.stages = stages
        self.console = console
        self.dry_run = dry_run
        self.hashes = st.HashCache(Path(root) / "hashes.json")
        self.fingerprints: dict[str, str] = {}
        self.results: list[StageResult] = []
        self._resolved: dict[str, dict[str, Any]] | None = None

    def say(self, text: str) -> None:
        self.console.print(text, highlight=False, markup=False, soft_wrap=True)

    def check(self) -> dict[str, dict[str, Any]]:
        """Resolve every stage's config and check its directory, before anything runs.

        Raises:
            UserError: a config the command refuses, or a directory that is not a stage's.
        """
        if self._resolved is None:
            for stage in self.stages:
                st.check_dir(stage)
            self._resolved = {s.id: s.resolved() for s in self.stages}
        return self._resolved

    def run(self) -> list[StageResult]:
        """Each stage in order; returns what happened to each."""
        resolved = self.check()
        total = len(self.stages)
        for i, stage in enumerate(self.stages, 1):
            result = self._one(stage, resolved[stage.id])
            self.results.append(result)
            if result.fingerprint is not None:
                self.fingerprints[stage.id] = result.fingerprint
            detail = f" ({result.reason})" if result.reason else ""
            timing = f" in {result.seconds:.1f} s" if result.seconds else ""
            self.say(f"[{i}/{total}] {stage.id}: {result.action}{timing}{detail}")
        return self.results

    def _inputs(self, stage: st.Stage, make: bool) -> tuple[dict[str, Path], dict[str, str]]:
        given, digests = {}, {}
        for role, inp in stage.inputs.items():
            path, hashed = inp.current(make)
            given[inp.key] = path
            if hashed.exists():
                digests[role] = self.hashes.digest(hashed)
        return given, digests

    def _one(self, stage: st.Stage, resolved: dict[str, Any]) -> StageResult:
        missing_up = [u for u in stage.upstream if u not in self.fingerprints]
        given, digests = self._inputs(stage, make=not self.dry_run and not missing_up)
        if missing_up or len(digests) < len(stage.inputs):
            if self.dry_run:
                return StageResult(stage, "waits", "after " + ", ".join(
                    missing_up or sorted(set(stage.inputs) - set(digests))))
            absent = sorted(set(stage.inputs) - set(digests))
            raise UserError(f"{stage.id}: input {', '.join(absent) or missing_up[0]} is "
                            "missing although its stage finished")
        upstream = {u: self.fingerprints[u] for u in stage.upstream}
        fp = st.fingerprint(stage.command, resolved, digests, upstream)
        old = st.read_state(stage)
        if old is not None and old.get("fingerprint") == fp:
            if old.get("status") == "done" and st.outputs_exist(stage):
                return StageResult(stage, "skipped", "unchanged", fp, state=old)
            resume = _can_resume(stage)
            reason = "interrupted run" + (", continued" if resume else ", started again")
        else:
            resume = old is not None and _extends_training(stage, old, resolved)
            reason = "not run yet" if old is None else st.changed(old, resolved, digests,
                                                                  upstream)
            reason += ", continued from the last checkpoint" if resume else ""
        if self.dry_run:
            return StageResult(stage, "would resume" if resume else "would run", reason, fp)
        return self._execute(stage, resolved, given, digests, upstream, fp, resume, reason)

    def _execute(self, stage: st.Stage, resolved: dict[str, Any], given: dict[str, Path],
                 digests: dict[str, str], upstream: dict[str, str], fp: str, resume: bool,
                 reason: str) -> StageResult:
        if not resume:
            st.clear_dir(stage)
        stage.dir.mkdir(parents=True, exist_ok=True)
        config_file = st.write_stage_config(stage)
        state = {"stage": stage.id, "command": stage.command, "status": "running",
                 "fingerprint": fp, "config": resolved,
                 "inputs": {role: {"path": str(stage.inputs[role].current(False)[1]),
                                   "sha256": d} for role, d in digests.items()},
                 "upstream": upstream, "command_line": stage.command_line(),
                 "started": st.now()}
        st.write_state(stage, state)
        self.say(f"{stage.id}: {'resuming' if resume else 'running'} `{state['command_line']}`")
        started = time.perf_counter()
        run_stage(stage, config_file, given, resume=resume)
        seconds = time.perf_counter() - started
        status = _manifest_status(stage.dir)
        if status in ("stopped", "interrupted"):
            raise KeyboardInterrupt
        if status != "finished" or not st.outputs_exist(stage):
            missing = [r for r in stage.outputs if not (stage.dir / r).exists()]
            raise UserError(f"{stage.id}: the run ended with status {status!r}"
                            + (f"; missing {', '.join(missing)}" if missing else ""))
        state.update(status="done", finished=st.now(), seconds=seconds)
        st.write_state(stage, state)
        return StageResult(stage, "resumed" if resume else "ran", reason, fp, seconds, state)
