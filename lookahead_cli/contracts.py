"""The contracts between the core and its plugins.

Every backend (simulator, policy, dynamics model, planner) is a plugin: a factory class
named by a Python entry point in one of the groups in :data:`GROUPS`. The core talks to
plugins only through the abstract classes below, so that a third party can add one by
installing a package.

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from pydantic import BaseModel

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
        self._default_pending: np.ndarray | None = None
        return [np.arange(self.num_envs)]

    def step_async(self, group: int, action: np.ndarray) -> None:
        """Start one control step of the rows of ``group`` (``action``:
        ``[len(rows), action_size]``, in the group's row order). At most one step per
        group is in flight, and groups are waited in the order they were started."""
        if group != 0 or getattr(self, "_default_pending", None) is not None:
            raise RuntimeError("this environment steps one group (0), one step at a time")
        self._default_pending = np.asarray(action)

    def step_wait(self, group: int) -> StepResult:
        """Finish the step :meth:`step_async` started for ``group``; the result holds
        that group's rows only, in its row order (same semantics as :meth:`step`)."""
        action = getattr(self, "_default_pending", None)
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


class PluginFactory(abc.ABC):
    """Base of every plugin factory (the object an entry point names).

    Attributes:
        Options: the pydantic model of the plugin's options; every field has a
            ``description`` so that ``lookahead plugins NAME`` can show it.
        summary: one line for the plugin table.
        api_version: the plugin API version this plugin was built for.
    """

    Options: ClassVar[type[BaseModel]]
    summary: ClassVar[str] = ""
    api_version: ClassVar[str] = API_VERSION


class SimulatorPlugin(PluginFactory):
    """Builds vectorized environments (and their task) from options."""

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
    """

    run_dir: Path
    total_steps: int
    device: torch.device
    seed: int
    resume_from: Path | None
    log: Any
    should_stop: Any
    transition_sink: Any = None


class PolicyPlugin(PluginFactory):
    """Trains, saves and loads policies."""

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
    def fit(self, model: DynamicsModel, data: Any, options: BaseModel, ctx: Any) -> dict[str, Any]:
        """Fit ``model`` on ``data`` (a dataset split); returns a summary of the fit."""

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
