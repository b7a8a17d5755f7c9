"""Export a finished train-policy run and fit-dynamics run as shipped artifacts.

``ship(policy_run, dynamics_run)`` writes ``<root>/<object>-<actuation>/policy`` and
``.../dynamics`` (root: ``$LOOKAHEAD_PRETRAINED`` or ``examples/pretrained``), each a
slim copy of its run directory that :func:`lookahead_cli.artifacts.load_policy_run` and
:func:`~lookahead_cli.artifacts.load_dynamics_run` load like the run itself:

* policy: ``config.yaml``, ``manifest.json``, ``report.json``, ``report.md``,
  ``learning_curve.png``, ``metrics.jsonl`` (thinned to at most 200 rows) and
  ``policy/`` (the final weights);
* dynamics: ``config.yaml``, ``manifest.json``, ``report.json``, ``report.md``,
  ``trajectory.png``, ``metrics.jsonl``, ``dataset.json`` and ``model/``.

Checkpoints, TensorBoard events and transitions are left out, and the PNG plots are
re-encoded with a 64-colour palette (about a quarter of the size; the run keeps the
full-colour originals). Each ``manifest.json`` is
the run's own (config, seed, commit, command line, input hashes) plus a ``shipped``
section: where it came from, when, the exporting commit, the command that made the run,
its headline metrics and the sha256 of every shipped file.

From a shell::

    python -m lookahead_cli.commands.ship POLICY_RUN DYNAMICS_RUN [--to ROOT]

or ``lookahead reproduce --ship`` at the end of a study.
"""

from __future__ import annotations

import datetime as _dt
import json
import shlex
import shutil
import tempfile
from pathlib import Path
from typing import Any

from .artifacts import pretrained_root, read_run_config
from .errors import UserError
from .runs import atomic_write_bytes, atomic_write_json, git_commit, sha256_of

POLICY_FILES = ("config.yaml", "report.json", "report.md", "learning_curve.png",
                "layout.json")
DYNAMICS_FILES = ("config.yaml", "report.json", "report.md", "trajectory.png",
                  "metrics.jsonl", "dataset.json", "layout.json")
#: Rows of a policy run's ``metrics.jsonl`` kept (evenly spaced, the last one always).
MAX_METRIC_ROWS = 200
POLICY_METRICS = ("steps", "wall_s", "steps_per_s", "episode_reward", "average_reward",
                  "consecutive_successes", "episode_length", "episodes")


def _json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


#: Colours of the palette the shipped PNG plots are re-encoded with.
PNG_COLOURS = 64


def slim_png(data: bytes) -> bytes:
    """A PNG re-encoded with a :data:`PNG_COLOURS`-colour palette, or ``data`` unchanged
    when that is not smaller (or the bytes are not an image Pillow can read)."""
    import io

    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as im:
            pal = im.convert("RGB").quantize(colors=PNG_COLOURS,
                                             method=Image.Quantize.MEDIANCUT)
    except (UnidentifiedImageError, OSError):
        return data
    out = io.BytesIO()
    pal.save(out, format="PNG", optimize=True)
    return out.getvalue() if out.tell() < len(data) else data


def _copy_tree(src: Path, dst: Path) -> None:
    for f in sorted(p for p in src.rglob("*") if p.is_file()):
        atomic_write_bytes(dst / f.relative_to(src), f.read_bytes())


def thin_metrics(path: Path, max_rows: int = MAX_METRIC_ROWS) -> str:
    """At most ``max_rows`` lines of a ``metrics.jsonl``, evenly spaced, last kept."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip()]
    if len(lines) <= max_rows:
        return "".join(ln + "\n" for ln in lines)
    step = (len(lines) - 1) / (max_rows - 1)
    keep = sorted({round(i * step) for i in range(max_rows)} | {len(lines) - 1})
    return "".join(lines[i] + "\n" for i in keep)


def _policy_metrics(report: dict[str, Any]) -> dict[str, Any]:
    return {k: report.get(k) for k in POLICY_METRICS if k in report}


def _dynamics_metrics(report: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"model": report.get("dynamics")}
    for split in ("train", "test"):
        if isinstance(report.get(split), dict):
            out[f"{split}_rmse"] = report[split].get("rmse")
    if isinstance(report.get("test"), dict):
        out["test_mae"] = report["test"].get("mae")
    if report.get("open_loop"):
        out["open_loop_rmse"] = {k: v.get("rmse") for k, v in report["open_loop"].items()}
    ds = report.get("dataset") or {}
    out["dataset"] = {k: ds.get(k) for k in ("sha256", "num_transitions", "num_episodes")}
    return out


def _export(src: Path, dst: Path, files: tuple[str, ...], weights: str,
            metrics: dict[str, Any], thin: bool) -> dict[str, str]:
    """Copy ``src``'s chosen files into the fresh directory ``dst``; write its manifest."""
    if not (src / weights).is_dir():
        raise UserError(f"{src} has no {weights}/ (not a finished run?)")
    manifest = _json(src / "manifest.json")
    if manifest.get("status") not in (None, "finished"):
        raise UserError(f"{src} did not finish (manifest status {manifest.get('status')!r}); "
                        "ship a finished run")
    for name in files:
        if (src / name).is_file():
            data = (src / name).read_bytes()
            atomic_write_bytes(dst / name, slim_png(data) if name.endswith(".png") else data)
    if thin and (src / "metrics.jsonl").is_file():
        atomic_write_bytes(dst / "metrics.jsonl", thin_metrics(src / "metrics.jsonl").encode())
    _copy_tree(src / weights, dst / weights)
    digests = {str(p.relative_to(dst)): sha256_of(p)
               for p in sorted(dst.rglob("*")) if p.is_file()}
    argv = manifest.get("argv") or []
    stage = _json(src / "stage.json")  # a run made by `lookahead reproduce`
    command_line = stage.get("command_line") or (
        shlex.join(["lookahead", *argv[1:]]) if argv else None)
    manifest["shipped"] = {
        "from": str(src.resolve()), "at": _dt.datetime.now(_dt.UTC).isoformat(),
        "commit": git_commit(), "run_commit": manifest.get("git_commit"),
        "command_line": command_line,
        "invoked_as": shlex.join(["lookahead", *argv[1:]]) if argv else None,
        "seed": manifest.get("seed"), "metrics": metrics, "weights": weights,
        "weights_sha256": sha256_of(dst / weights), "files": digests,
        "left_out": "checkpoints, tensorboard, transitions; PNG plots re-encoded with a "
                    f"{PNG_COLOURS}-colour palette" + (
            f"; metrics.jsonl thinned to at most {MAX_METRIC_ROWS} rows" if thin else ""),
    }
    atomic_write_json(dst / "manifest.json", manifest)
    return digests


def _publish(path: Path) -> None:
    """World-readable modes (temporary files are created private)."""
    for p in [path, *path.rglob("*")]:
        p.chmod(0o755 if p.is_dir() else 0o644)


def _replace_dir(new: Path, final: Path) -> None:
    """Put ``new`` at ``final``, replacing what was there (old copy removed last)."""
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{_dt.datetime.now():%H%M%S%f}")
        final.rename(old)
    new.rename(final)
    if old is not None:
        shutil.rmtree(old)


def ship(policy_run: Path, dynamics_run: Path, root: Path | None = None,
         check: bool = True) -> dict[str, Any]:
    """Export ``policy_run`` and ``dynamics_run`` to ``<root>/<object>-<actuation>/``.

    Args:
        policy_run: a finished train-policy run directory.
        dynamics_run: a finished fit-dynamics run directory (its model must fit the
            policy's task).
        root: where the artifacts go (default: :func:`~lookahead_cli.artifacts.pretrained_root`).
        check: load both from their new place and check they fit the task.

    Returns:
        ``{"dir", "object", "actuation", "size_bytes", "policy": {...}, "dynamics": {...}}``.

    Raises:
        UserError: not finished runs, or a model that does not fit the policy's task.
    """
    policy_run, dynamics_run = Path(policy_run), Path(dynamics_run)
    pcfg = read_run_config(policy_run) if (policy_run / "config.yaml").is_file() else {}
    if "sim" not in pcfg or "policy" not in pcfg:
        raise UserError(f"{policy_run} is not a train-policy run (no sim/policy in config.yaml)")
    if "dynamics" not in (read_run_config(dynamics_run)
                          if (dynamics_run / "config.yaml").is_file() else {}):
        raise UserError(f"{dynamics_run} is not a fit-dynamics run")
    options = pcfg["sim"].get("options") or {}
    obj, act = options.get("object"), options.get("actuation")
    if not obj or not act:
        raise UserError(f"{policy_run}: its simulator options name no object/actuation")
    base = Path(root) if root is not None else pretrained_root()
    final = base / f"{obj}-{act}"
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=base))
    try:
        pol = _export(policy_run, tmp / "policy", POLICY_FILES, "policy",
                      _policy_metrics(_json(policy_run / "report.json")), thin=True)
        dyn = _export(dynamics_run, tmp / "dynamics", DYNAMICS_FILES, "model",
                      _dynamics_metrics(_json(dynamics_run / "report.json")), thin=False)
        if check:
            check_shipped(tmp)
        _publish(tmp)
        _replace_dir(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    size = sum(p.stat().st_size for p in final.rglob("*") if p.is_file())
    return {"dir": str(final), "object": obj, "actuation": act, "size_bytes": size,
            "policy": {"from": str(policy_run), "files": sorted(pol)},
            "dynamics": {"from": str(dynamics_run), "files": sorted(dyn)}}


def check_shipped(path: Path) -> None:
    """Load ``path/policy`` and ``path/dynamics`` and check they fit the policy's task.

    Raises:
        UserError: either does not load, or they do not fit the task.
    """
    import torch

    from .artifacts import load_dynamics_run, load_policy_run
    from .config import load_choice
    from .planning.plugin import check_compatible

    device = torch.device("cpu")
    prun = load_policy_run(Path(path) / "policy", device, role="shipped policy")
    drun = load_dynamics_run(Path(path) / "dynamics", device, role="shipped dynamics")
    _entry, factory, options = load_choice(prun.sim.model_copy(deep=True), prefix="sim")
    check_compatible(factory.make_task(options), prun.policy, drun.model)
