"""Stages of a study: what each runs, what it reads, and its fingerprint.

A stage is one command run into its own directory (``<study>/<object>-<actuation>/<stage>``)
with its config in ``stage.yaml`` (passed as ``--config``) and its state in
``stage.json``. The stage's *fingerprint* is the sha256 of its resolved config (every
field of the command's config model, defaults filled in, input paths left out), the
sha256 of each input artifact (a policy's weights, a dataset, a model's weights) and the
fingerprints of the stages it depends on. A stage is skipped when ``stage.json`` says it
finished with the same fingerprint and its outputs exist; otherwise it runs again, and
so does every stage after it, since their fingerprints hold its own.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .. import config as cfgmod
from ..errors import UserError
from ..runs import atomic_write_json, atomic_write_text, sha256_of

STATE_FILE = "stage.json"
CONFIG_FILE = "stage.yaml"


@dataclass
class Input:
    """An artifact a stage reads.

    Attributes:
        path: what the command is given (a run directory or a file).
        hashed: what is hashed into the fingerprint (``path`` itself when ``None``),
            e.g. ``policy/`` of a train-policy run.
        key: how the command gets it: its keyword argument (``policy_run``, ``dataset``).
        resolve: computes ``path`` when the stage is about to run (``make=True``) or
            only looks (``make=False``), for inputs known only then.
    """

    path: Path
    key: str
    hashed: Path | None = None
    resolve: Callable[[bool], Path] | None = None

    def current(self, make: bool) -> tuple[Path, Path]:
        """``(path given, path hashed)`` now."""
        if self.resolve is not None:
            path = self.resolve(make)
            return path, path
        return self.path, self.hashed or self.path


@dataclass
class Stage:
    """One command of the study.

    Attributes:
        id: ``<object>-<actuation>/<name>``, e.g. ``cube-full/fit-dynamics``.
        command: the ``lookahead`` subcommand (``benchmark cost`` for the cost grid).
        dir: its run directory.
        config: its config (``stage.yaml``), without input paths.
        model: the command's config model (validates and resolves ``config``).
        inputs: artifacts it reads, by role.
        upstream: ids of the stages it depends on.
        outputs: paths (relative to ``dir``) that must exist when it has finished.
        inherited: plugin-choice fields the command takes from its input run (collect's
            simulator): not validated or filled in here.
        resumable: an interrupted run continues in its directory (train-policy from its
            last checkpoint; sweeps skip their finished cells).
        table: what the stage's report feeds in the study report.
    """

    id: str
    command: str
    dir: Path
    config: dict[str, Any]
    model: type[cfgmod.CommandConfig]
    inputs: dict[str, Input] = field(default_factory=dict)
    upstream: list[str] = field(default_factory=list)
    outputs: list[str] = field(default_factory=lambda: ["report.json"])
    inherited: tuple[str, ...] = ()
    resumable: bool = False
    table: str = ""

    def resolved(self) -> dict[str, Any]:
        """The stage's config resolved by its command's model, input paths left out.

        Every plugin choice that names its plugin is validated and filled in with the
        plugin's defaults (a choice without a name is the input run's, resolved by the
        command itself).

        Raises:
            UserError: a value the command refuses (prefixed with the stage id).
        """
        try:
            res = cfgmod.resolve(self.model, None, None, _flatten(self.config),
                                 load_plugins=False)
            for name in type(res.config).model_fields:
                choice = getattr(res.config, name)
                if (isinstance(choice, cfgmod.PluginChoice) and choice.name is not None
                        and name not in self.inherited):
                    cfgmod.load_choice(choice, prefix=name)
        except UserError as exc:
            raise UserError(f"{self.id}: {exc}") from exc
        dumped = res.config.model_dump(mode="json")
        for inp in self.inputs.values():
            dumped.pop(inp.key, None)
        return dumped

    def command_line(self) -> str:
        """The ``lookahead`` command line that runs this stage by hand."""
        parts = ["lookahead", self.command]
        for inp in self.inputs.values():
            parts += [f"--{inp.key.replace('_', '-')}", str(inp.current(False)[0])]
        parts += ["--config", str(self.dir / CONFIG_FILE), "--run-dir", str(self.dir)]
        if self.command in ("collect", "fit-dynamics"):
            parts.append("--force")
        return " ".join(parts)


def _flatten(config: dict[str, Any]) -> dict[str, Any]:
    """A config as resolve() flags: one dotted path per leaf, plugin options kept whole."""
    out: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict) and value and not prefix.endswith("options"):
            for key, sub in value.items():
                walk(f"{prefix}.{key}" if prefix else key, sub)
        else:
            out[prefix] = value

    walk("", config)
    return out


# --------------------------------------------------------------------------- hashing


class HashCache:
    """sha256 of artifacts, remembered by (relative path, size, mtime) of their files.

    A study checks every input of every stage on each invocation; hashing a large
    dataset again only when one of its files changed keeps a resumed study fast.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            self.entries: dict[str, Any] = json.loads(self.path.read_text())
        except (OSError, json.JSONDecodeError):
            self.entries = {}

    @staticmethod
    def signature(path: Path) -> list[Any]:
        files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        out = []
        for f in files:
            st = f.stat()
            out.append([str(f.relative_to(path)) if path.is_dir() else f.name, st.st_size,
                        st.st_mtime_ns])
        return out

    def digest(self, path: Path) -> str:
        """sha256 of a file or directory (see :func:`lookahead_cli.runs.sha256_of`)."""
        path = Path(path)
        key = str(path.resolve())
        sig = self.signature(path)
        entry = self.entries.get(key)
        if entry is not None and entry.get("signature") == sig:
            return str(entry["sha256"])
        digest = sha256_of(path)
        self.entries[key] = {"signature": sig, "sha256": digest}
        atomic_write_json(self.path, self.entries)
        return digest


# --------------------------------------------------------------------------- state


def fingerprint(command: str, resolved: dict[str, Any], inputs: dict[str, str],
                upstream: dict[str, str]) -> str:
    """sha256 of what decides a stage's result."""
    blob = json.dumps({"command": command, "config": resolved, "inputs": inputs,
                       "upstream": upstream}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def read_state(stage: Stage) -> dict[str, Any] | None:
    """The stage's ``stage.json``, or ``None``."""
    try:
        data = json.loads((stage.dir / STATE_FILE).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def write_state(stage: Stage, state: dict[str, Any]) -> None:
    atomic_write_json(stage.dir / STATE_FILE, state)


def write_stage_config(stage: Stage) -> Path:
    """Write ``stage.yaml`` (the ``--config`` the command gets); returns its path."""
    path = stage.dir / CONFIG_FILE
    atomic_write_text(path, yaml.safe_dump(stage.config, sort_keys=False))
    return path


def outputs_exist(stage: Stage) -> bool:
    return all((stage.dir / rel).exists() for rel in stage.outputs)


def diff_paths(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Dotted paths of the leaves where two nested configs differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        out: list[str] = []
        for key in sorted(set(old) | set(new), key=str):
            out += diff_paths(old.get(key), new.get(key), f"{prefix}{key}.")
        return out
    return [] if old == new else [prefix.rstrip(".")]


def changed(old: dict[str, Any], resolved: dict[str, Any], inputs: dict[str, str],
            upstream: dict[str, str]) -> str:
    """Why a stage's fingerprint differs from its last run (for the progress line)."""
    reasons = []
    keys = diff_paths(old.get("config") or {}, resolved)
    if keys:
        reasons.append("config " + ", ".join(keys))
    old_in = {k: v.get("sha256") for k, v in (old.get("inputs") or {}).items()}
    roles = diff_paths(old_in, inputs)
    if roles:
        reasons.append("input " + ", ".join(roles))
    ups = diff_paths(old.get("upstream") or {}, upstream)
    if ups:
        reasons.append("upstream " + ", ".join(ups))
    return "; ".join(reasons) or "fingerprint"


def now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat()


def check_dir(stage: Stage) -> None:
    """Refuse a stage directory that holds files but no ``stage.json`` (not a study's).

    Raises:
        UserError: it is not a directory, or holds files a stage did not write.
    """
    path = stage.dir
    if not path.exists():
        return
    if not path.is_dir():
        raise UserError(f"{stage.id}: {path} exists and is not a directory")
    if any(path.iterdir()) and not (path / STATE_FILE).exists():
        raise UserError(f"{stage.id}: {path} holds files that no reproduce stage wrote "
                        "(no stage.json); move it away or choose another --run-dir")


def clear_dir(stage: Stage) -> None:
    """Empty the stage's directory before a fresh run (see :func:`check_dir`)."""
    import shutil

    check_dir(stage)
    if stage.dir.exists():
        shutil.rmtree(stage.dir)
