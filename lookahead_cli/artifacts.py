"""Loading what earlier runs produced: trained policies and fitted dynamics models.

Layout of the run directories that later commands read:

* ``train-policy``: ``config.yaml`` (its resolved config: ``sim`` and ``policy``
  choices), ``policy/`` (the final policy, written by the policy plugin's
  ``Policy.save``), ``checkpoints/`` (periodic, ``last`` and ``best``) and, when kept,
  ``transitions.h5``.
* ``fit-dynamics``: ``config.yaml`` (``dynamics`` choice), ``model/`` (written by
  ``DynamicsModel.save``) and ``dataset.json`` (the dataset's attributes: layout,
  simulator and its options).

Shipped artifacts (:func:`shipped`): ``<root>/<object>-<actuation>/policy`` and
``.../dynamics`` are such run directories, slimmed by
:func:`lookahead_cli.artifacts_ship.ship`. The root is ``$LOOKAHEAD_PRETRAINED`` when
set, else ``examples/pretrained`` of the source tree this package runs from (an editable
install), else ``examples/pretrained`` under the working directory.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from . import checks, registry
from .config import DynamicsChoice, PolicyChoice, SimulatorChoice, load_choice
from .errors import UserError
from .layouts import FullLayout, read_run_layout
from .runs import require_run_dir

#: Environment variable that points the shipped artifacts somewhere else.
PRETRAINED_ENV = "LOOKAHEAD_PRETRAINED"

#: ``examples/pretrained`` of the source tree (``lookahead_cli/..``).
SOURCE_PRETRAINED = Path(__file__).resolve().parents[1] / "examples" / "pretrained"

#: How to make shipped artifacts, quoted in the error when they are missing.
MAKE_SHIPPED = "lookahead reproduce --profile cpu --objects {obj} --actuations {act} --ship"


def pretrained_root() -> Path:
    """Where the shipped artifacts live.

    ``$LOOKAHEAD_PRETRAINED`` when set; else ``examples/pretrained`` of the source tree
    when it exists (an editable install or a checkout); else ``./examples/pretrained``
    when that exists; else the source-tree path (so that errors name it).
    """
    env = os.environ.get(PRETRAINED_ENV)
    if env:
        return Path(env).expanduser()
    if SOURCE_PRETRAINED.is_dir():
        return SOURCE_PRETRAINED
    local = Path.cwd() / "examples" / "pretrained"
    return local if local.is_dir() else SOURCE_PRETRAINED


def shipped(obj: str, actuation: str, role: str, root: Path | None = None) -> Path:
    """The shipped ``policy`` or ``dynamics`` run directory of ``obj`` and ``actuation``.

    Args:
        obj: object name (``cube``, ``egg``, ``parallelepiped``).
        actuation: ``full`` or ``under``.
        role: ``policy`` or ``dynamics``.
        root: the artifacts' root (default: :func:`pretrained_root`).

    Raises:
        UserError: not shipped; says which path is missing, how to make it and which
            flag gives a run instead.
    """
    base = Path(root) if root is not None else pretrained_root()
    path = base / f"{obj}-{actuation}" / role
    if not (path / "config.yaml").is_file():
        flag = "--policy-run" if role == "policy" else "--dynamics-run"
        kind = "train-policy" if role == "policy" else "fit-dynamics"
        raise UserError(
            f"no shipped {role} artifacts for {obj} ({actuation}): {path} is missing; "
            f"make them with `{MAKE_SHIPPED.format(obj=obj, act=actuation)}` (or set "
            f"{PRETRAINED_ENV}=DIR), or pass {flag} DIR (a {kind} run)")
    return path


@dataclass
class PolicyRun:
    """A trained policy and the simulator settings it was trained with.

    Attributes:
        path: the run directory.
        policy: the loaded policy.
        sim: the simulator choice of the training run (name and full options).
        policy_choice: the policy plugin choice (name and options).
        weights: the directory the policy was loaded from (hashed into manifests).
        layout: the layout it was trained on: the run's ``layout.json``, else (a run
            from before layouts were recorded) the layout its simulator gives for the
            recorded options; ``None`` when that simulator is not installed.
    """

    path: Path
    policy: Any
    sim: SimulatorChoice
    policy_choice: PolicyChoice
    weights: Path
    layout: FullLayout | None = None


@dataclass
class DynamicsRun:
    """A fitted dynamics model and where it came from.

    ``layout`` is the layout of the data it was fitted on: the run's ``layout.json``,
    else its ``dataset.json``, else the model's own state layout and action size.
    """

    path: Path
    model: Any
    choice: DynamicsChoice
    weights: Path
    dataset_attrs: dict[str, Any]
    layout: FullLayout | None = None


def read_run_config(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load((Path(path) / "config.yaml").read_text()) or {}
    except yaml.YAMLError as exc:
        raise UserError(f"{path}/config.yaml is not valid YAML") from exc
    if not isinstance(data, dict):
        raise UserError(f"{path}/config.yaml does not hold a config mapping")
    return data


def locate_policy(path: Path | None, role: str = "--policy-run") -> tuple[Path, Path]:
    """The run directory and the policy directory that ``path`` names: a finished
    ``train-policy`` run (its ``policy/``), or one checkpoint of a run
    (``RUN/checkpoints/NAME``, also of a run still training), used with that run's config.

    Raises:
        UserError: a missing flag or directory, or not a finished run nor a checkpoint.
    """
    if path is not None and Path(path).parent.name == "checkpoints" and Path(path).is_dir():
        return require_run_dir(Path(path).parent.parent, role), Path(path)
    run = require_run_dir(path, role, must_have="policy")
    return run, run / "policy"


def load_policy_run(path: Path | None, device: Any, role: str = "--policy-run") -> PolicyRun:
    """Load the policy that ``path`` names (see :func:`locate_policy`) with its run's
    simulator settings.

    Raises:
        UserError: missing directory, not a train-policy run, or an unloadable policy.
    """
    path, weights = locate_policy(path, role)
    cfg = read_run_config(path)
    if "policy" not in cfg or "sim" not in cfg:
        raise UserError(f"{role}: {path} is not a train-policy run (no policy/sim in config)")
    choice = PolicyChoice.model_validate(cfg["policy"])
    factory = registry.load("policy", choice.name)
    try:
        policy = factory.load(weights, device)
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise UserError(f"{role}: cannot load the policy in {weights}: {exc}") from exc
    policy = checks.checked_policy(policy, checks.label_of(factory))
    sim = SimulatorChoice.model_validate(cfg["sim"])
    return PolicyRun(path, policy, sim, choice, weights,
                     read_run_layout(path) or _derived_layout(sim))


def load_run_checkpoint(run: Path, checkpoint: str, device: Any) -> PolicyRun:
    """Load checkpoint ``checkpoint`` (a name under ``run/checkpoints``, e.g. ``last``) of
    the train-policy run ``run``, with the run's simulator settings (the benchmark
    scripts' entry point).

    Raises:
        UserError: ``run`` is not a train-policy run, it has no such checkpoint, or the
            policy does not load.
    """
    run = Path(run)
    if not (run / "config.yaml").is_file():
        raise UserError(f"{run} is not a train-policy run (no config.yaml)")
    path = run / "checkpoints" / checkpoint
    if not path.is_dir():
        raise UserError(f"{run} has no checkpoint {checkpoint!r} (under {run / 'checkpoints'})")
    return load_policy_run(path, device, "run")


def _derived_layout(sim: SimulatorChoice) -> FullLayout | None:
    """The layout ``sim``'s plugin gives for its options (``None``: not installed, or
    options it no longer takes; whatever uses the run then fails on them itself)."""
    if not any(e.name == sim.name for e in registry.list_plugins("simulator")):
        return None
    try:
        _entry, factory, options = load_choice(sim.model_copy(deep=True), prefix="sim")
        return FullLayout.of_task(factory.make_task(options), sim.name)
    except UserError:
        return None


def load_dynamics_run(path: Path | None, device: Any, role: str = "--dynamics-run") -> DynamicsRun:
    """Load the fitted model of a ``fit-dynamics`` run directory.

    Raises:
        UserError: missing directory, not a fit-dynamics run, or an unloadable model.
    """
    import json

    path = require_run_dir(path, role, must_have="model")
    cfg = read_run_config(path)
    if "dynamics" not in cfg:
        raise UserError(f"{role}: {path} is not a fit-dynamics run (no dynamics in config)")
    choice = DynamicsChoice.model_validate(cfg["dynamics"])
    entry, factory, _opts = load_choice(choice, prefix="dynamics")
    weights = path / "model"
    try:
        model = factory.load(weights, device)
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise UserError(f"{role}: cannot load the model in {weights}: {exc}") from exc
    model = checks.checked_dynamics(model, checks.label_of(factory))
    attrs_path = path / "dataset.json"
    attrs = json.loads(attrs_path.read_text()) if attrs_path.exists() else {}
    layout = read_run_layout(path) or (
        FullLayout.from_attrs(attrs) if "layout" in attrs
        else FullLayout(model.layout, int(model.action_size)))
    return DynamicsRun(path, model, choice, weights, attrs, layout)
