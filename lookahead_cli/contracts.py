"""The contracts between the core and its plugins.

Every backend (simulator, policy, dynamics model, planner) is a plugin: a factory class
named by a Python entry point in one of the groups in :data:`GROUPS`. The core talks to
plugins only through the abstract classes below, so that a third party can add one by
installing a package.

What the core reads from a plugin object is declared here: the abstract classes hold
what every plugin provides; the ``@runtime_checkable`` protocols (optional capabilities:
:class:`CurriculumEnv` and those under *capabilities* below) hold what some provide. The
core asks for one with ``isinstance``, never with ``getattr``; the checking wrappers of
:mod:`lookahead_cli.checks` offer exactly the capabilities of the object they wrap.

Conventions shared by every contract:

* Arrays crossing a process boundary (simulator results) are ``numpy.float32``;
  everything a network touches is a ``torch.Tensor``.
* A *state* is a flat vector laid out by a :class:`StateLayout`; a *goal* is task
  context (for the hand: a goal quaternion) kept out of the state.
* Batches lead: ``state`` is ``[batch, layout.size]``, ``action`` is
  ``[batch, action_size]``.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np
import torch
from pydantic import BaseModel

if TYPE_CHECKING:
    from .data.reader import DatasetSplits
    from .task.curriculum import GoalCurriculumOptions
    from .task.demo_starts import DemoStartOptions, TeacherStarts

#: Version of the plugin API. A plugin declares the version it was built for in its
#: factory's ``api_version``; the core refuses a plugin whose major version differs.
API_VERSION = "1.0"

#: Entry-point groups, keyed by the kind of plugin.
GROUPS: dict[str, str] = {
    "simulator": "lookahead.simulators",
    "policy": "lookahead.policies",
    "dynamics": "lookahead.dynamics",
    "planner": "lookahead.planners",
}


# --------------------------------------------------------------------------- state


@dataclass(frozen=True)
class StateLayout:
    """Names and sizes of the components of a flat state vector, in order.

    Attributes:
        components: ``(name, size)`` pairs in the order they appear in the state.
    """

    components: tuple[tuple[str, int], ...]

    @property
    def size(self) -> int:
        """Total length of the state vector."""
        return sum(n for _, n in self.components)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.components)

    def slices(self) -> dict[str, slice]:
        """Map each component name to its slice of the state vector."""
        out: dict[str, slice] = {}
        start = 0
        for name, n in self.components:
            out[name] = slice(start, start + n)
            start += n
        return out

    def slice(self, name: str) -> slice:
        """The slice of component ``name``.

        Raises:
            KeyError: if the layout has no such component.
        """
        return self.slices()[name]

    def has(self, name: str) -> bool:
        return name in self.names

    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly description: names, sizes and slice bounds."""
        return {
            "size": self.size,
            "components": [
                {"name": name, "size": n, "start": s.start, "stop": s.stop}
                for (name, n), s in zip(self.components, self.slices().values())
            ],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StateLayout:
        return cls(tuple((c["name"], int(c["size"])) for c in data["components"]))

    def describe(self) -> str:
        """One line, e.g. ``joint_pos[17] joint_vel[17] ... = 61``."""
        parts = " ".join(f"{name}[{n}]" for name, n in self.components)
        return f"{parts} = {self.size}"


# --------------------------------------------------------------------------- task


class Task(abc.ABC):
    """The task mathematics: pure, batched torch functions.

    The simulator computes its reward with :meth:`reward` on every real transition and
    the planner calls the same function on imagined ones, so the two always agree.

    Attributes:
        layout: the state layout this task reads.
        action_size: length of an action vector (actions live in ``[-1, 1]``).
        goal_size: length of the goal vector (0 for a task without goals).
        obs_size: length of :meth:`observe`'s output.
    """

    layout: StateLayout
    action_size: int
    goal_size: int
    obs_size: int

    @abc.abstractmethod
    def observe(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Policy and value input for ``state`` under ``goal``: ``[B, obs_size]``."""

    @abc.abstractmethod
    def reward(
        self,
        state: torch.Tensor,
        action: torch.Tensor,
        next_state: torch.Tensor,
        goal: torch.Tensor,
    ) -> torch.Tensor:
        """Reward of the transition ``state --action--> next_state``: ``[B]``."""

    @abc.abstractmethod
    def success(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Whether ``state`` reaches ``goal``: bool ``[B]``."""

    @abc.abstractmethod
    def fallen(self, state: torch.Tensor) -> torch.Tensor:
        """Whether the episode must end in ``state`` (the object fell): bool ``[B]``."""

    def describe(self) -> dict[str, Any]:
        """Settings worth recording in a manifest or dataset (JSON-friendly)."""
        return {}


@runtime_checkable
class AchievedGoalTask(Protocol):
    """Optional capability of a :class:`Task` whose goals are a function of the state:
    the goal a state achieves (hindsight experience replay's "achieved goal",
    Andrychowicz et al. 2017). ``train-policy``'s ``demo_starts.hindsight`` relabels a
    teacher's states with the goals its later states achieved.
    """

    def achieved_goal(self, state: torch.Tensor) -> torch.Tensor:
        """The goal ``state`` reaches exactly: ``[B, goal_size]``, so that
        ``success(state, achieved_goal(state))`` holds."""
        ...


# --------------------------------------------------------------------------- simulator


@dataclass
class StepResult:
    """What a vectorized environment returns from :meth:`VectorEnv.step`.

    Autoreset is *same-step*: where an episode ended, ``state`` and ``goal`` already
    belong to the new episode and the last state of the old one is in
    ``info["final_state"]`` (rows valid where ``terminated | truncated``).

    Attributes:
        state: ``[n, layout.size]`` float32, the state after the step (or after reset).
        goal: ``[n, goal_size]`` float32, the goal for the next step (a new goal after
            a success).
        reward: ``[n]`` float32, ``task.reward(state_t, action, final_next_state, goal_t)``.
        terminated: ``[n]`` bool, the episode ended by the task (the object fell).
        truncated: ``[n]`` bool, the episode ended by the time limit.
        info: ``final_state`` ``[n, S]``; ``success`` ``[n]`` bool (goal reached this
            step); and, valid where the episode ended, ``episode_return``,
            ``episode_length``, ``episode_successes`` (``[n]`` float32, NaN elsewhere).
    """

    state: np.ndarray
    goal: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    info: dict[str, np.ndarray] = field(default_factory=dict)


class VectorEnv(abc.ABC):
    """A batch of ``num_envs`` copies of one task, gymnasium vector-env style.

    Attributes:
        num_envs: number of copies.
        task: the task mathematics (reward, success, observation).
        max_episode_steps: time limit of an episode, in control steps.
        control_dt: seconds of simulated time per control step.
    """

    num_envs: int
    task: Task
    max_episode_steps: int
    control_dt: float
    #: The action of the default :meth:`step_async`'s step in flight (``None``: none).
    _default_pending: np.ndarray | None = None

    @property
    def layout(self) -> StateLayout:
        return self.task.layout

    @abc.abstractmethod
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Reset every copy; returns ``(state [n, S], goal [n, G])``.

        The same ``seed`` gives the same initial states, goals and trajectories.
        """

    @abc.abstractmethod
    def step(self, action: np.ndarray) -> StepResult:
        """Apply ``action`` (``[n, action_size]`` in ``[-1, 1]``) for one control step."""

    # -- stepping groups of rows apart (optional) -------------------------------------
    #
    # A trainer can keep the simulator busy while it computes actions: it steps one
    # group of rows while it acts for another. An environment that can do that returns
    # several groups from ``row_groups`` and overrides ``step_async``/``step_wait``; the
    # defaults below are one group of all rows, stepped synchronously, so every
    # environment supports the calls and a trainer needs a single code path.

    def row_groups(self, parts: int) -> list[np.ndarray]:
        """At most ``parts`` disjoint groups of row indices, together every row once,
        that :meth:`step_async` steps apart; the default is one group of all rows.

        Each call replaces the groups of the one before; no step may be in flight.
        """
        self._default_pending = None
        return [np.arange(self.num_envs)]

    def step_async(self, group: int, action: np.ndarray) -> None:
        """Start one control step of the rows of ``group`` (``action``:
        ``[len(rows), action_size]``, in the group's row order). At most one step per
        group is in flight, and groups are waited in the order they were started."""
        if group != 0 or self._default_pending is not None:
            raise RuntimeError("this environment steps one group (0), one step at a time")
        self._default_pending = np.asarray(action)

    def step_wait(self, group: int) -> StepResult:
        """Finish the step :meth:`step_async` started for ``group``; the result holds
        that group's rows only, in its row order (same semantics as :meth:`step`)."""
        action = self._default_pending
        if group != 0 or action is None:
            raise RuntimeError(f"no step in flight for group {group}")
        self._default_pending = None
        return self.step(action)

    def render(self, index: int = 0, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB frame ``[height, width, 3]`` uint8 of copy ``index``."""
        raise NotImplementedError(f"{type(self).__name__} cannot render")

    def close(self) -> None:
        """Release worker processes and simulator clients."""

    def __enter__(self) -> VectorEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------- plugins


@runtime_checkable
class CurriculumEnv(Protocol):
    """Optional capability of a :class:`VectorEnv` whose task difficulty follows a
    curriculum (the in-hand goal curriculum, :mod:`lookahead_cli.task.curriculum`).

    The curriculum is a training setting (``train-policy``'s ``curriculum``), not part
    of the task: evaluation, collection and planning see the task's own goals. The
    training stage starts it with :meth:`set_curriculum` before the first reset; a
    trainer that finds the capability (``isinstance(env, CurriculumEnv)``) logs
    :meth:`curriculum_metrics` with its other metrics and keeps :meth:`curriculum_state`
    in its checkpoints, so that a resumed run continues the curriculum where it stood.
    """

    def set_curriculum(self, options: GoalCurriculumOptions) -> None:
        """Draw goals by a curriculum from now on (before the first reset).

        ``options.restarts`` (``share`` above 0: start that share of episodes from
        archived states) is part of the request: a simulator that cannot set its copies
        to a state must refuse it with a :class:`~lookahead_cli.errors.UserError`
        rather than ignore it. So is ``options.schedule`` (a simulator option stepped
        through values, taken by each copy at its next episode start, with the level's
        ``sim_options``): a simulator that cannot change that option during a run, or
        refuses one of its values, raises a ``UserError`` too.
        """
        ...

    def curriculum_state(self) -> dict[str, Any]:
        """JSON-friendly progress of the curriculum (``{}`` when none is in use)."""
        ...

    def load_curriculum_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`curriculum_state`'s output (ignores ``{}``)."""
        ...

    def curriculum_metrics(self) -> dict[str, float]:
        """Numbers to log now (``{}`` when no curriculum is in use)."""
        ...


@runtime_checkable
class StartStateEnv(Protocol):
    """Optional capability of a :class:`VectorEnv` whose copies can start training
    episodes from given states with given goals (``train-policy``'s ``demo_starts``:
    states a teacher passed through shortly before it reached its goal, the starts of
    Nair et al. 2018 and the backward curriculum of Salimans and Chen 2018).

    The training stage calls :meth:`set_start_states` once, before the first reset;
    evaluation, collection and planning never do, so they start from spawns. With a
    schedule (``options.start_lookback``) the simulator keeps it
    (:class:`~lookahead_cli.task.demo_starts.StartSchedule`) and, to log it and resume
    it, is also a :class:`CurriculumEnv` whose ``curriculum_metrics`` and
    ``curriculum_state`` include it.
    """

    def set_start_states(self, starts: TeacherStarts, options: DemoStartOptions) -> None:
        """Start a ``options.share`` of later episodes, episode by episode at random,
        from a row of ``starts.state`` (the task's layout, loaded as the oracle loads a
        row) with the goal of the same row, among the rows at most the schedule's
        window of steps before their success; the goals after the first are drawn as
        usual.

        Raises:
            UserError: the simulator cannot set its copies to a state, or the rows do
                not fit its task.
        """
        ...


class PluginFactory(abc.ABC):
    """Base of every plugin factory (the object an entry point names).

    Attributes:
        Options: the pydantic model of the plugin's options; every field has a
            ``description`` so that ``lookahead plugins NAME`` can show it.
        summary: one line for the plugin table.
        api_version: the plugin API version this plugin was built for.
        plugin_label: how errors name the plugin (entry point and distribution), set
            by :func:`lookahead_cli.registry.load`; ``None`` for a factory built
            directly.
    """

    Options: ClassVar[type[BaseModel]]
    summary: ClassVar[str] = ""
    api_version: ClassVar[str] = API_VERSION
    plugin_label: str | None = None


class SimulatorPlugin(PluginFactory):
    """Builds vectorized environments (and their task) from options.

    Attributes:
        shortcuts: fields of :attr:`Options` that get a flag of their own on the commands
            that take a simulator: ``("object",)`` gives ``--object``, which sets
            ``sim.options.object`` (``friction_scale`` gives ``--friction-scale``), its help
            the field's description. Each is a top-level field of type ``str``, ``int``,
            ``float``, ``bool`` or a ``Literal``. The commands read it from the class an
            entry point names, without building the factory (:func:`lookahead_cli.registry.
            shortcuts`), so that module should import no engine.
    """

    shortcuts: ClassVar[tuple[str, ...]] = ()

    @abc.abstractmethod
    def make_task(self, options: BaseModel) -> Task:
        """The task for these options, without starting any simulator."""

    @abc.abstractmethod
    def make_env(self, options: BaseModel, num_envs: int, seed: int) -> VectorEnv:
        """Start ``num_envs`` copies. The caller closes the environment."""

    def describe(self, options: BaseModel) -> dict[str, Any]:
        """Options worth recording in datasets and reports (object, actuation, ...)."""
        return options.model_dump(mode="json")


class Policy(abc.ABC):
    """A trained (or training) policy with its value function.

    Attributes:
        obs_size: length of the observation it takes.
        action_size: length of the action it returns.
    """

    obs_size: int
    action_size: int

    @abc.abstractmethod
    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        """Actions ``[B, action_size]`` in ``[-1, 1]`` for a batch of observations."""

    @abc.abstractmethod
    def distribution_and_value(
        self, obs: torch.Tensor
    ) -> tuple[torch.distributions.Distribution, torch.Tensor]:
        """The action distribution and ``V(obs)`` ``[B]`` in one call (normalisers applied).

        Samples of the distribution are *pre-clip* actions; callers clip to ``[-1, 1]``.
        """

    @abc.abstractmethod
    def save(self, directory: Path) -> None:
        """Write weights (safetensors) and metadata (JSON) into ``directory``."""


class TransitionSink(Protocol):
    """Receives one step of real transitions of every copy (``numpy`` arrays)."""

    def __call__(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray,
                 goal: np.ndarray, reward: np.ndarray, terminated: np.ndarray,
                 truncated: np.ndarray) -> None: ...


@dataclass(frozen=True)
class Demonstrations:
    """A teacher's transitions for a learner to imitate (``train-policy --demos``): rows
    of a transition dataset whose layout the core has checked against the task's.

    Attributes:
        state: ``[N, S]`` float32 states the teacher acted in.
        goal: ``[N, G]`` float32 goals it acted for (observations are
            ``task.observe(state, goal)``).
        action: ``[N, A]`` float32 actions it took, in ``[-1, 1]``.
        source: the dataset's path (for messages and metrics).
        next_state: ``[N, S]`` float32 each step's outcome (the final state where an
            episode ended), for learners that replay transitions (``None``: not read).
        terminated: ``[N]`` bool, the step ended its episode by the task (a fall).
        episode_end: ``[N]`` bool, the row is the last of its episode in the rows
            given (the rows run in time order within each episode).
    """

    state: np.ndarray
    goal: np.ndarray
    action: np.ndarray
    source: str = ""
    next_state: np.ndarray | None = None
    terminated: np.ndarray | None = None
    episode_end: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.state.shape[0])


@dataclass
class TrainContext:
    """What the core hands a policy plugin's trainer.

    Attributes:
        run_dir: the run directory (checkpoints go to ``run_dir / "checkpoints"``).
        total_steps: environment steps to train for, over all copies.
        device: torch device for the networks.
        seed: the run's seed.
        resume_from: a checkpoint directory to continue from, or ``None``.
        log: ``log(step, metrics)``: records a metrics row (``metrics.jsonl`` and
            TensorBoard) and updates the progress display.
        should_stop: returns ``True`` once Ctrl-C or SIGTERM was received.
        transition_sink: if not ``None``, called with each batch of real transitions
            ``(state, action, next_state, goal, reward, terminated, truncated)`` for the
            dynamics dataset.
        demonstrations: a teacher's transitions to imitate, for a plugin whose
            :attr:`PolicyPlugin.learns_from_demonstrations` is ``True`` (``None``: none).
        init_from: a policy directory of this plugin (a finished run's ``policy/`` or a
            checkpoint) whose networks start a fresh run, for a plugin whose
            :attr:`PolicyPlugin.warm_starts` is ``True``; the optimiser, schedule and
            counters start fresh (``None``: random initialisation; ignored on resume).
    """

    run_dir: Path
    total_steps: int
    device: torch.device
    seed: int
    resume_from: Path | None
    log: Callable[[int, Mapping[str, Any]], None]
    should_stop: Callable[[], bool]
    transition_sink: TransitionSink | None = None
    demonstrations: Demonstrations | None = None
    init_from: Path | None = None


class PolicyPlugin(PluginFactory):
    """Trains, saves and loads policies.

    Attributes:
        learns_from_demonstrations: ``train`` uses ``ctx.demonstrations`` (the core
            refuses ``train-policy --demos`` for a plugin that does not).
        warm_starts: ``train`` starts from ``ctx.init_from``'s networks (the core
            refuses ``train-policy --init-from`` for a plugin that does not).
    """

    learns_from_demonstrations: ClassVar[bool] = False
    warm_starts: ClassVar[bool] = False

    @abc.abstractmethod
    def train(self, env: VectorEnv, options: BaseModel, ctx: TrainContext) -> Policy:
        """Train on ``env``; saves checkpoints under ``ctx.run_dir``; returns the policy."""

    @abc.abstractmethod
    def load(self, directory: Path, device: torch.device) -> Policy:
        """Load a policy that :meth:`Policy.save` wrote."""


class DynamicsModel(abc.ABC):
    """A deterministic model ``next_state = f(state, action)``.

    Attributes:
        layout: the state layout it was built for.
        action_size: the action length it was built for.
    """

    layout: StateLayout
    action_size: int

    @abc.abstractmethod
    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Next states ``[B, S]``; eval mode, no gradient, deterministic."""

    @abc.abstractmethod
    def save(self, directory: Path) -> None:
        """Write weights (safetensors), normalisers and metadata (JSON)."""


class DynamicsPlugin(PluginFactory):
    """Builds, fits, saves and loads dynamics models."""

    @abc.abstractmethod
    def create(
        self, layout: StateLayout, action_size: int, options: BaseModel, device: torch.device
    ) -> DynamicsModel:
        """A new, untrained model."""

    @abc.abstractmethod
    def fit(self, model: DynamicsModel, data: DatasetSplits, options: BaseModel,
            ctx: TrainContext) -> dict[str, Any]:
        """Fit ``model`` on ``data`` (the dataset's train/validation/test splits);
        ``ctx.total_steps`` is the epoch budget (0 when the options declare none, see
        :class:`EpochBudget`). Returns a JSON-friendly summary of the fit."""

    @abc.abstractmethod
    def load(self, directory: Path, device: torch.device) -> DynamicsModel:
        """Load a model that :meth:`DynamicsModel.save` wrote."""


class Planner(abc.ABC):
    """Chooses one action per real state."""

    @abc.abstractmethod
    def plan(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Actions ``[B, action_size]`` for states ``[B, S]`` under goals ``[B, G]``."""

    def reset(self) -> None:
        """Forget any state between episodes."""


class PlannerPlugin(PluginFactory):
    """Builds planners from a task, a policy and a dynamics model."""

    @abc.abstractmethod
    def create(
        self,
        options: BaseModel,
        task: Task,
        policy: Policy,
        dynamics: DynamicsModel,
        device: torch.device,
        seed: int,
    ) -> Planner:
        """A planner for this task."""


# --------------------------------------------------------------------------- capabilities
#
# What some plugin objects offer beyond their contract. The core checks for one with
# ``isinstance`` and works without it.


@runtime_checkable
class GoalGeometry(Protocol):
    """A task that can say, for any state (real or imagined), how far the object is from
    its goal orientation and how far it has strayed from where it should be held: what a
    search that ranks plans by their closest approach needs (the ``cem`` planner's
    ``score: reach``). The built-in in-hand task has both."""

    def rotation_distance(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Angle (rad) between the object's orientation in ``state`` ``[B, S]`` and
        ``goal`` ``[B, G]``: ``[B]``, 0 at the goal."""
        ...

    def goal_distance(self, state: torch.Tensor) -> torch.Tensor:
        """Distance (m) of the object from the point it should be held at: ``[B]``."""
        ...


@runtime_checkable
class TrainingOutcome(Protocol):
    """A policy :meth:`PolicyPlugin.train` returned that says how training ended.

    Attributes:
        status: ``"finished"`` (the step budget was reached) or ``"stopped"`` (Ctrl-C
            or SIGTERM); ``None`` for a policy that was loaded, not trained.
        trained_steps: environment steps, over all copies, the policy was trained for.

    Without it the core reports ``"finished"`` and the last step its log received.
    """

    status: str | None
    trained_steps: int


@runtime_checkable
class Discounted(Protocol):
    """A policy whose value function was trained with a discount (or a planner that
    discounts imagined rewards); the planner uses a policy's as its default ``gamma``."""

    @property
    def gamma(self) -> float:
        """The discount factor in ``[0, 1]``."""
        ...


@runtime_checkable
class OnDevice(Protocol):
    """A policy or dynamics model that says where its tensors live (inputs are moved
    there); without it the core feeds it CPU tensors."""

    @property
    def device(self) -> torch.device:
        """The torch device of its parameters."""
        ...


@runtime_checkable
class ParameterCount(Protocol):
    """A policy or dynamics model that can count its trainable parameters (benchmarks
    report it beside the timings)."""

    def num_parameters(self) -> int:
        """The number of scalar parameters."""
        ...


@runtime_checkable
class WorkerProcesses(Protocol):
    """A vectorized environment that steps its copies in worker processes; benchmarks
    read their CPU time."""

    @property
    def worker_pids(self) -> list[int]:
        """Process ids of the live workers (empty when it steps in-process)."""
        ...


@runtime_checkable
class RawStepRate(Protocol):
    """A simulator plugin that can time a plain simulator loop without the environment
    around it (``benchmark sim``'s baseline)."""

    def raw_steps_per_s(self, options: BaseModel, num_envs: int, actions: np.ndarray,
                        clock: Callable[[], float] | None = None) -> float:
        """Control steps per second over ``num_envs`` copies replaying ``actions``
        ``[steps, num_envs, action_size]``, timed by ``clock`` (default
        ``time.perf_counter``)."""
        ...


class Oracle(Protocol):
    """The simulator itself as a transition function: every row's physics set from its
    state, one control step run, the next state read (what :class:`TransitionOracle`
    makes)."""

    def next_states(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Next states ``[B, S]`` float32 of states ``[B, S]`` and actions ``[B, A]``
        (each row simulated from its state alone, rows independent)."""
        ...

    def close(self) -> None:
        """Free the simulator."""
        ...


@runtime_checkable
class TransitionOracle(Protocol):
    """A simulator plugin whose physics can be set from a state row: the ``oracle``
    dynamics plugin plans with the simulator itself (a perfect model, up to what the
    state leaves out, such as contact caches)."""

    def make_oracle(self, options: BaseModel) -> Oracle:
        """An :class:`Oracle` of the task these options describe."""
        ...


@runtime_checkable
class EpochBudget(Protocol):
    """Dynamics-plugin options that bound a fit by a number of passes over the data."""

    max_epochs: int

