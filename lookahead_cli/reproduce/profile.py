"""Study profiles: the budget of every stage of ``lookahead reproduce``.

A profile is the config of the ``reproduce`` command (:class:`StudyProfile`). The named
profiles are YAML files in ``examples/profiles/`` (``tiny``, ``cpu``, ``paper``);
``--profile FILE.yaml`` takes any other file. The profile is the lowest config layer:
``--config`` files, ``--set field=value`` and the command's flags go on top, so
``--set fit.epochs=5`` changes one stage's budget.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Optional

from pydantic import Field, field_validator, model_validator

from ..config import CommandConfig, DynamicsChoice, Options, PolicyChoice
from ..errors import UserError
from ..sweeps.grid import parse_grid, parse_names

#: ``examples/profiles`` of the source tree (``lookahead_cli/..``).
PROFILES_DIR = Path(__file__).resolve().parents[2] / "examples" / "profiles"

OBJECTS = ("cube", "egg", "parallelepiped")
ACTUATIONS = ("full", "under")


def _names(value: Any, flag: str, choices: tuple[str, ...]) -> Any:
    if isinstance(value, str):
        return parse_names(value, flag, list(choices))
    return value


class StudySim(Options):
    """The simulator every stage uses (object and actuation are set per stage)."""

    name: str = Field("pybullet", description="Simulator plugin (group "
                      "lookahead.simulators). The paper's scale needs a GPU simulator plugin.")
    options: dict[str, Any] = Field(
        default_factory=dict, description="Simulator options laid under every stage (e.g. "
        "{task: {max_episode_steps: 8}} for the tiny profile); validated by the plugin.")


class TrainStage(Options):
    """``train-policy``: the PPO policy and value function."""

    policy: PolicyChoice = Field(default_factory=PolicyChoice, description="Policy plugin "
                                 "and its options (default: ppo with its own defaults).")
    steps: int = Field(1_000_000, gt=0, description="Environment steps, summed over copies "
                       "(paper: 8192 envs x 50,000 = 409.6 M).")
    num_envs: int = Field(32, gt=0, description="Environment copies stepped together "
                          "(paper: 8192 on Isaac Gym).")
    workers: int = Field(1, ge=1, description="Simulator worker processes "
                         "(sim.options.num_workers); at most the CPU count pays.")
    max_transitions: Optional[int] = Field(
        None, gt=0, description="Keep at most this many training transitions (the first "
        "ones) for fit-dynamics (None: all; about 0.6 kB each, gzip-compressed).")
    torch_threads: Optional[int] = Field(None, gt=0, description="torch threads of the "
                                         "learner (None: train-policy's default, 1).")


class DatasetStage(Options):
    """Where fit-dynamics gets its transitions."""

    source: Literal["training", "collect"] = Field(
        "training", description="training: the transitions kept by train-policy (the "
        "paper's datasets were extracted from the training runs); collect: a `collect` "
        "stage samples the trained policy afresh.")
    transitions: int = Field(200_000, gt=0, description="collect: transitions to collect.")
    noise: float = Field(0.0, ge=0.0, description="collect: std of Gaussian action noise.")
    num_envs: int = Field(16, gt=0, description="collect: copies per worker.")
    workers: int = Field(1, ge=1, description="collect: worker processes.")


class FitStage(Options):
    """``fit-dynamics``: the dynamics model, one plugin choice per actuation."""

    full: DynamicsChoice = Field(
        default_factory=lambda: DynamicsChoice(name="modular"),
        description="Model of the fully-actuated hand (paper: the modular model).")
    under: DynamicsChoice = Field(
        default_factory=lambda: DynamicsChoice(name="mlp"),
        description="Model of the under-actuated hand (paper: the MLP alone).")
    epochs: Optional[int] = Field(None, ge=1, description="Maximum epochs (sets "
                                  "options.max_epochs of both; None: the plugin's).")
    torch_threads: Optional[int] = Field(None, gt=0, description="torch threads "
                                         "(None: torch's default).")


class EvalStage(Options):
    """``plan-eval``: PPO against PPO-MPC on the same starts."""

    episodes: int = Field(20, ge=1, description="Episodes per method (the paper does not "
                          "say how many it ran).")
    num_envs: int = Field(4, ge=1, description="Environment copies stepped together.")
    horizon: int = Field(2, ge=1, description="H (paper: 2).")
    trajectories: int = Field(1024, ge=1, description="N (paper: 1024).")
    elites: int = Field(2, ge=1, description="E (paper: 2).")
    timing_steps: int = Field(50, ge=0, description="Control steps timed with one "
                              "environment for runtime per success (0: not measured).")


class GeneralizeStage(Options):
    """``generalize``: density sweep and cross-object guiding."""

    density: list[float] = Field(
        [0.5, 1, 2, 4, 8, 16, 32], description="Density multipliers, a list or a grid "
        "such as 0.5..32 (paper: 0.5 to 32 by factors of 2); [] skips the sweep.")
    density_objects: list[str] = Field(
        ["cube"], description="Objects whose density is swept, among the chosen ones "
        "(paper: the cube only).")
    cross_object: bool = Field(True, description="Guide the policy of policy_object with "
                               "each other chosen object's model (paper table guide).")
    policy_object: str = Field("cube", description="Object whose policy is guided on the "
                               "others (paper: cube).")
    episodes: int = Field(10, ge=1, description="Episodes per method and value.")
    num_envs: int = Field(4, ge=1, description="Environment copies per cell.")
    workers: Optional[int] = Field(1, ge=0, description="Cells run side by side (0: in "
                                   "this process; None: the CPU count).")

    @field_validator("density", mode="before")
    @classmethod
    def _grid(cls, value: Any) -> Any:
        if isinstance(value, str | int | float):
            return parse_grid(str(value), flag="generalize.density", positive=True)
        return value

    @field_validator("density_objects", mode="before")
    @classmethod
    def _objects(cls, value: Any) -> Any:
        return _names(value, "generalize.density_objects", OBJECTS)


class CostStage(Options):
    """``benchmark cost``: seconds per step and runtime per success over (H, N, E)."""

    enabled: bool = Field(True, description="Run the cost grid.")
    horizon: list[int] = Field([1, 2], description="H values (paper setting 2).")
    trajectories: list[int] = Field([256, 1024], description="N values (paper: 1024).")
    elites: list[int] = Field([2], description="E values (paper: 2).")
    episodes: int = Field(4, ge=1, description="Episodes per cell.")
    num_envs: int = Field(4, ge=1, description="Environment copies per cell.")
    timing_steps: int = Field(50, ge=1, description="Control steps timed per cell.")
    workers: Optional[int] = Field(1, ge=0, description="Cells side by side (1: timings "
                                   "do not compete; 0: in this process).")

    @field_validator("horizon", "trajectories", "elites", mode="before")
    @classmethod
    def _grid(cls, value: Any, info: Any) -> Any:
        if isinstance(value, str | int):
            return parse_grid(str(value), flag=f"cost.{info.field_name}", integer=True,
                              positive=True)
        return value


class StudyProfile(CommandConfig):
    """Config of ``reproduce``: which study to run and the budget of every stage."""

    name: str = Field("custom", description="Profile name (recorded in the report).")
    description: str = Field("", description="What this profile is for.")
    warning: Optional[str] = Field(None, description="Printed on stderr before the study "
                                   "starts (e.g. that it needs a GPU simulator).")
    objects: list[str] = Field(["cube"], description="Objects studied: cube, egg, "
                               "parallelepiped (--objects A,B).")
    actuations: list[str] = Field(["full"], description="Actuations studied: full, under "
                                  "(--actuations A,B).")
    sim: StudySim = Field(default_factory=StudySim, description="Simulator.")
    train: TrainStage = Field(default_factory=TrainStage, description="train-policy.")
    dataset: DatasetStage = Field(default_factory=DatasetStage, description="Dataset.")
    fit: FitStage = Field(default_factory=FitStage, description="fit-dynamics.")
    evaluate: EvalStage = Field(default_factory=EvalStage, description="plan-eval.")
    generalize: GeneralizeStage = Field(default_factory=GeneralizeStage,
                                        description="generalize.")
    cost: CostStage = Field(default_factory=CostStage, description="benchmark cost.")

    @field_validator("objects", mode="before")
    @classmethod
    def _objects(cls, value: Any) -> Any:
        return _names(value, "--objects", OBJECTS)

    @field_validator("actuations", mode="before")
    @classmethod
    def _actuations(cls, value: Any) -> Any:
        return _names(value, "--actuations", ACTUATIONS)

    @model_validator(mode="after")
    def _check(self) -> StudyProfile:
        if not self.objects or not self.actuations:
            raise ValueError("objects and actuations need at least one name each")
        for field, names, choices in (("objects", self.objects, OBJECTS),
                                      ("actuations", self.actuations, ACTUATIONS)):
            bad = [n for n in names if n not in choices]
            if bad:
                raise ValueError(f"{field}: unknown {bad[0]!r}; choose from "
                                 f"{', '.join(choices)}")
        return self


def profile_path(name: str | Path) -> Path:
    """The YAML file of a named profile (``examples/profiles/<name>.yaml``) or a path.

    Raises:
        UserError: neither a file nor a known profile name.
    """
    path = Path(name)
    if path.suffix in (".yaml", ".yml") or path.is_file():
        if not path.is_file():
            raise UserError(f"--profile: file not found: {path}")
        return path
    named = PROFILES_DIR / f"{name}.yaml"
    if named.is_file():
        return named
    known = sorted(p.stem for p in PROFILES_DIR.glob("*.yaml")) if PROFILES_DIR.is_dir() else []
    hint = f"known: {', '.join(known)}" if known else f"{PROFILES_DIR} is missing"
    raise UserError(f"--profile {name!r}: no such profile ({hint}); or pass a YAML file")
