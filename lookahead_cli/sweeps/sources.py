"""Where the cells of an evaluation sweep get their policy, model and simulator options.

Shared by ``generalize`` and ``benchmark cost``: the config fields both commands take
(:class:`EvalSweepConfig`), the shipped artifacts (``examples/pretrained``), and
:class:`Sources`, which loads each policy and dynamics run once in the driver (so that a
missing or incompatible artifact is one line before any cell starts) and resolves the
full simulator options of each cell.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from pydantic import BaseModel, Field, field_validator

from .. import registry
from ..artifacts import DynamicsRun, PolicyRun, load_dynamics_run, load_policy_run
from ..artifacts import shipped as _shipped
from ..config import (
    CommandConfig,
    PlannerChoice,
    PluginChoice,
    SimOverride,
    SimulatorChoice,
    lay_sim_over,
    validate_options,
)
from ..errors import UserError
from ..runs import RunDir, sha256_of
from .grid import parse_names
from .options import SweepOptions

#: The shipped artifacts' root; ``None``: :func:`lookahead_cli.artifacts.pretrained_root`
#: (``$LOOKAHEAD_PRETRAINED``, else ``examples/pretrained``). Tests may point it elsewhere.
PRETRAINED: Optional[Path] = None


class EvaluationConfig(CommandConfig):
    """Fields of every evaluation of PPO against PPO-MPC: plan-eval (one cell) and the
    sweeps (many)."""

    sim: SimOverride = Field(default_factory=SimOverride, description="Simulator: the "
                             "policy run's, with these options laid over it (e.g. object).")
    planner: PlannerChoice = Field(default_factory=PlannerChoice, description="Planner "
                                   "(PPO-MPC).")
    policy_run: Optional[Path] = Field(None, description="train-policy run directory, or "
                                       "one of its checkpoints (RUN/checkpoints/NAME; "
                                       "default: the shipped artifacts).")
    dynamics_run: Optional[Path] = Field(None, description="fit-dynamics run directory "
                                         "(default: the shipped artifacts).")
    episodes: int = Field(20, ge=1, description="Episodes per method (the same starts "
                          "for both methods).")
    num_envs: int = Field(4, ge=1, description="Environment copies stepped together.")
    ppo_deterministic: bool = Field(True, description="PPO acts with the policy's mean "
                                    "action (true) or samples it (false); the planner "
                                    "always samples its imagined actions.")
    timing_steps: int = Field(0, ge=0, description="Control steps timed per method with "
                              "one environment for seconds per step (0: not measured, "
                              "runtime per success is then null).")


class EvalSweepConfig(EvaluationConfig):
    """Fields every evaluation sweep shares (plan-eval's, plus the objects and grid)."""

    object: Optional[list[str]] = Field(None, description="Object(s) evaluated "
                                        "(default: the policy run's).")
    policy_object: Optional[str] = Field(None, description="Object the policy was trained "
                                         "on (picks the shipped policy) (default: the "
                                         "evaluated object).")
    sweep: SweepOptions = Field(default_factory=SweepOptions, description="Executor.")

    @field_validator("object", mode="before")
    @classmethod
    def _objects(cls, value: Any) -> Any:
        if isinstance(value, str):
            return parse_names(value, "object")
        return value


@functools.cache
def plugin_factory(kind: str, name: str) -> Any:
    """The factory of plugin ``name``, loaded once per process (a registry lookup reads
    every installed distribution's metadata; a sweep needs the same few many times)."""
    return registry.load(kind, name)


def resolve_choice(choice: PluginChoice, prefix: str) -> tuple[Any, BaseModel]:
    """``(factory, options)`` of a plugin choice, filling its options' defaults in place.

    :func:`lookahead_cli.config.load_choice` with the factory cached.

    Raises:
        UserError: unknown plugin, failed import, or options that fail validation.
    """
    factory = plugin_factory(choice.kind, choice.name)
    return factory, validate_options(factory, choice, prefix)


def shipped(obj: str, actuation: str, role: str) -> Path:
    """The shipped ``policy`` or ``dynamics`` run of ``obj`` and ``actuation``
    (:func:`lookahead_cli.artifacts.shipped` under :data:`PRETRAINED`).

    Raises:
        UserError: not shipped (says which path and flag).
    """
    return _shipped(obj, actuation, role, root=PRETRAINED)


@dataclass
class Sources:
    """Loads each artifact once and builds the shared part of every cell config.

    Args:
        cfg: the command's validated config.
        device: torch device the driver loads artifacts on (for checks only).
    """

    cfg: EvaluationConfig
    device: Any
    _policies: dict[Path, PolicyRun] = field(default_factory=dict)
    _models: dict[Path, DynamicsRun] = field(default_factory=dict)
    _hashes: dict[Path, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        first = self.policy(self.cfg.policy_run) if self.cfg.policy_run is not None else None
        sim = lay_sim_over(first.sim if first else None, self.cfg.sim)
        self.sim_name = str(sim.name)
        self.sim_factory, opts = resolve_choice(sim, "sim")
        dumped = opts.model_dump(mode="json")
        self.actuation = dumped.get("actuation")
        swept = self.cfg.object if isinstance(self.cfg, EvalSweepConfig) else None
        self.objects = list(swept or [dumped.get("object")])
        self.policy_object = (self.cfg.policy_object if isinstance(self.cfg, EvalSweepConfig)
                              else None)

    # -- artifacts -------------------------------------------------------------------

    def policy(self, path: Path) -> PolicyRun:
        path = Path(path).resolve()
        if path not in self._policies:
            self._policies[path] = load_policy_run(path, self.device)
        return self._policies[path]

    def model(self, path: Path) -> DynamicsRun:
        path = Path(path).resolve()
        if path not in self._models:
            self._models[path] = load_dynamics_run(path, self.device)
        return self._models[path]

    def digest(self, path: Path) -> str:
        path = Path(path).resolve()
        if path not in self._hashes:
            self._hashes[path] = sha256_of(path)
        return self._hashes[path]

    def policy_path(self, obj: str) -> Path:
        """The policy run guiding on ``obj``: the flag, else the shipped one."""
        if self.cfg.policy_run is not None:
            path = Path(self.cfg.policy_run).resolve()
            trained = self.policy(path).sim.options.get("object")
            want = self.policy_object
            if want is not None and trained is not None and trained != want:
                raise UserError(f"--policy-object {want}: the policy in {path} was trained on "
                                f"{trained}")
            return path
        return shipped(self.policy_object or obj, str(self.actuation), "policy").resolve()

    def dynamics_path(self, obj: str) -> Path:
        """The dynamics run of ``obj``: the flag, else the shipped one."""
        if self.cfg.dynamics_run is not None:
            if len(self.objects) > 1:
                raise UserError("--dynamics-run names one model, but several objects are "
                                "evaluated; run one object at a time or use the shipped "
                                "artifacts")
            return Path(self.cfg.dynamics_run).resolve()
        return shipped(obj, str(self.actuation), "dynamics").resolve()

    # -- cells -----------------------------------------------------------------------

    def sim_choice(self, obj: str, prun: PolicyRun, **overrides: Any) -> dict[str, Any]:
        """The full simulator choice of a cell evaluating ``obj`` (defaults filled in):
        the policy run's options, then ``sim.options``, then the object, actuation and
        the swept values."""
        options = dict(lay_sim_over(prun.sim, self.cfg.sim.model_copy(
            update={"name": self.sim_name})).options)
        if obj is not None:  # a simulator without objects has no object option
            options["object"] = obj
        if self.actuation is not None:
            options["actuation"] = self.actuation
        options.update(overrides)
        choice = SimulatorChoice(name=self.sim_name, options=options)
        resolve_choice(choice, "sim")
        return choice.model_dump(mode="json")

    def planner_choice(self, policy: PolicyRun, **overrides: Any) -> dict[str, Any]:
        """The full planner choice (a planner without a gamma takes the policy's when it
        is built: :func:`lookahead_cli.planning.plugin.resolve_gamma`)."""
        base = self.cfg.planner
        choice = PlannerChoice(name=base.name, options={**base.options, **overrides})
        resolve_choice(choice, "planner")
        return choice.model_dump(mode="json")

    def cell_config(self, obj: str, methods: list[str], sim_overrides: dict[str, Any],
                    planner_overrides: dict[str, Any] | None = None,
                    timing_steps: int | None = None) -> dict[str, Any]:
        """Everything one cell evaluating ``obj`` needs, checked here first.

        Raises:
            UserError: a missing artifact, options that fail validation, or a policy or
                model that does not fit the task.
        """
        from ..layouts import require_runs_match
        from ..planning.plugin import check_compatible

        ppath = self.policy_path(obj)
        prun = self.policy(ppath)
        sim = self.sim_choice(obj, prun, **sim_overrides)
        config: dict[str, Any] = {
            "methods": list(methods),
            "sim": sim,
            "policy_run": str(ppath),
            "policy_sha256": self.digest(prun.weights),
            "episodes": self.cfg.episodes,
            "num_envs": self.cfg.num_envs,
            "seed": self.cfg.seed,
            "device": self.cfg.device,
            "ppo_deterministic": self.cfg.ppo_deterministic,
            "timing_steps": self.cfg.timing_steps if timing_steps is None else timing_steps,
        }
        if "ppo-mpc" in methods:
            dpath = self.dynamics_path(obj)
            drun = self.model(dpath)
            factory, options = resolve_choice(SimulatorChoice.model_validate(sim), "sim")
            task = factory.make_task(options)
            require_runs_match(task, self.sim_name, prun, drun)  # before any cell runs
            check_compatible(task, prun.policy, drun.model)
            config.update({"dynamics_run": str(dpath),
                           "dynamics_sha256": self.digest(drun.weights),
                           "planner": self.planner_choice(prun, **(planner_overrides or {}))})
        return config

    @property
    def policy_runs(self) -> list[PolicyRun]:
        """Every policy run loaded so far."""
        return list(self._policies.values())

    @property
    def dynamics_runs(self) -> list[DynamicsRun]:
        """Every dynamics run loaded so far."""
        return list(self._models.values())

    def record_inputs(self, run: RunDir) -> None:
        """Hash every artifact the cells read into the run's manifest."""
        for path, prun in self._policies.items():
            run.inputs[f"policy-run:{path}"] = self.digest(prun.weights)
        for path, drun in self._models.items():
            run.inputs[f"dynamics-run:{path}"] = self.digest(drun.weights)
