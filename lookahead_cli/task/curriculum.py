"""Goal curricula for the in-hand task: goals near the object's orientation, widening.

A goal far from the object earns almost no shaped reward (the slope of
``1 / (rot + eps)`` is 0.23 per rad at 2 rad against 11 per rad at 0.2 rad), so a policy
that starts from random goals rarely sees the bonus. A curriculum draws each goal at an
angular distance of at most ``max_angle`` from the object's orientation at the moment the
goal is drawn, and widens ``max_angle`` as the share of goals reached rises. Stages change
the family of rotations: ``yaw`` (about the world's vertical axis: the object stays on
the face it rests on), ``tilt`` (about a horizontal axis of uniform heading: pitch and
roll alone, the part of a 3-D turn a yaw policy lacks), ``yaw_tilt`` (a yaw at any angle
plus a tilt that widens: it starts from the goals a yaw policy reaches), ``face_down``
(a roll onto a neighbouring face, then a yaw), ``roll`` (``tilt``'s goals, scored
ignoring any turn about the vertical axis: the task's ``goal_metric: tilt``, so that
rolling the object over, the skill 3-D goals need, is learned without the yaw's
precision), ``faces`` (the paper's uniform goals, kept to those within ``max_angle`` of
lying on a face: any face down, any yaw, a tilt that widens; from ``MAX_REST_TILT`` on,
every uniform goal), and ``any`` (a rotation about a uniformly drawn axis; at ``max_angle = pi``
this is the paper's uniform goal on SO(3)). After the goal stages a curriculum may
step a simulator option through values (:class:`SimScheduleOptions`: the cube's edge
``rounding`` from a rounded box down to the sharp one), each copy taking the new value
when its next episode starts.

The curriculum's bookkeeping (:class:`GoalCurriculum`) is plain Python, fed with the
outcome of every goal a vector environment saw (reached, or abandoned when its episode
ended), so that the level is the same whatever the number of worker processes. Its state
is a small JSON-friendly dict the trainer keeps in its checkpoints.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import torch
from pydantic import Field, model_validator

from ..config import Options
from . import quat

Stage = Literal["yaw", "tilt", "yaw_tilt", "face_down", "roll", "faces", "any"]

#: the farthest any orientation lies from one resting on a face of its bounding box
#: (a body diagonal pointing down: ``arccos(1 / sqrt(3))``)
MAX_REST_TILT = math.acos(1.0 / math.sqrt(3.0))
#: A stage is at its widest from here on (pi, less what a config's ``3.14159`` leaves
#: out): its next promotion starts the next stage
WIDEST = math.pi - 1e-4


class RestartOptions(Options):
    """Training episodes that start from states training itself reached (a start
    curriculum, after Go-Explore's restarts and the reverse curricula of Florensa et al.
    2017): the simulator keeps an archive of states in which the object is held tilted
    off the palm, a pose a policy reaches rarely from a spawn, and starts a share of its
    episodes there, with a goal drawn as at any episode start. Evaluation, collection and
    planning always start from spawns."""

    share: float = Field(
        0.0, ge=0, lt=1, description="Share of training episodes that start from an "
        "archived state instead of a spawn, episode by episode at random, once the archive "
        "holds a state (0: off, every episode from a spawn).",
    )
    min_tilt: float = Field(
        0.15, ge=0, le=MAX_REST_TILT, description="A state joins the archive only when "
        "the object lies at least this far (rad) off resting on a face of its bounding "
        "box on the palm, measured against the palm's normal (so an object lying flat on "
        "a pitched palm is not tilted).",
    )
    tilt_heading: float | None = Field(
        None, ge=-math.pi, le=math.pi, description="... and, when set, it is tilted about "
        "an axis whose heading (rad, from the world's x axis toward its y axis) lies "
        "within tilt_heading_spread of this one or of the opposite heading (the axis is "
        "the palm's normal crossed with the object's nearest body axis): 0 keeps tilts "
        "toward the thumb or the little finger, the ones the paper's palm cannot pitch. "
        "None: any axis.",
    )
    tilt_heading_spread: float = Field(
        0.4, gt=0, le=math.pi / 2, description="Half-width (rad) of the headings kept "
        "about tilt_heading (unused without it).",
    )
    max_speed: float = Field(
        0.05, gt=0, description="... and its linear speed is at most this (m/s): held, "
        "not falling.",
    )
    max_angular_speed: float = Field(
        3.0, gt=0, description="... and its angular speed at most this (rad/s), where the "
        "state holds the object's angular velocity.",
    )
    max_distance: float = Field(
        0.04, gt=0, description="... and it lies within this distance (m) of its spawn "
        "point (the task's fall_distance is 0.20).",
    )
    capacity: int = Field(
        4096, gt=0, description="States the archive holds; once full, each new state "
        "replaces the oldest.",
    )
    add_per_step: int = Field(
        4, gt=0, description="At most this many qualifying states join the archive per "
        "control step, drawn at random among the step's, so that one long hold does not "
        "fill it.",
    )
    pool: int = Field(
        64, gt=0, description="States each worker process holds to start episodes from, "
        "drawn again from the archive every refresh_every control steps.",
    )
    refresh_every: int = Field(
        64, gt=0, description="Control steps between redraws of the workers' pools.",
    )


class SimScheduleOptions(Options):
    """A simulator option stepped through values once the goal stages are done: a
    curriculum over the task itself rather than its goals (e.g. ``rounding``: a box with
    rounded edges, then sharper ones, down to the task's own shape). The share of goals
    reached over the last ``window`` goals moves it a value on, or back. Each copy takes
    a new value when its next episode starts (no episode is cut short); evaluation,
    collection and planning keep the simulator's own option. A simulator that cannot
    change the option during a run refuses it when the curriculum is set."""

    option: str | None = Field(
        None, description="The simulator option (a field of sim.options) to step, e.g. "
        "'rounding' (None: no schedule).",
    )
    values: list[float] = Field(
        [], description="Its values in order, the easiest first; the last is usually the "
        "task's own (sim.options' value, which evaluation keeps).",
    )
    promote_at: float = Field(
        0.3, gt=0, le=1, description="Share of goals reached, over a full window, at "
        "which the next value is taken.",
    )
    demote_at: float | None = Field(
        None, ge=0, lt=1, description="Share of goals reached, over a full window, below "
        "which the previous value is taken again (None: never goes back).",
    )
    window: int = Field(
        2048, gt=0, description="Goal outcomes the share is computed over; the window "
        "restarts after each change.",
    )
    review_share: float = Field(
        0.0, ge=0, lt=1, description="Share of episodes, drawn episode by episode, that "
        "run on one of the values before the current one (uniformly), so that the easier "
        "shapes stay in training while the current one is learned, as automatic domain "
        "randomization trains on the whole range reached (OpenAI et al. 2019). Only "
        "episodes on the current value count toward the window. 0: every episode on the "
        "current value.",
    )

    @model_validator(mode="after")
    def _check(self) -> SimScheduleOptions:
        if self.option is not None and not self.values:
            raise ValueError("curriculum.schedule.values is empty: give the option's "
                             "values, the easiest first")
        if self.option is None and self.values:
            raise ValueError("curriculum.schedule.values needs curriculum.schedule.option")
        if self.demote_at is not None and self.demote_at >= self.promote_at:
            raise ValueError("curriculum.schedule.demote_at must be below its promote_at")
        return self


class GoalCurriculumOptions(Options):
    """A goal curriculum: stages of goal families, each widening in angle."""

    enabled: bool = Field(
        False, description="Draw goals by the curriculum (False: the task's goal_mode)."
    )
    stages: list[Stage] = Field(
        ["yaw", "face_down", "any"], min_length=1,
        description="Goal families in order: 'yaw' (about the vertical axis), 'tilt' "
        "(about a horizontal axis of uniform heading), 'yaw_tilt' (a yaw at any angle, "
        "then a tilt of up to max_angle about a horizontal axis), 'face_down' "
        "(a quarter turn onto a neighbouring face, then a yaw), 'roll' (tilt's goals, "
        "scored ignoring any turn about the vertical axis), 'faces' (uniform goals within "
        "max_angle of a pose lying on a face, whatever the object's orientation: any "
        "face down, any yaw; all uniform goals from 0.955 rad on), 'any' (about a "
        "uniform axis; uniform on SO(3) once max_angle reaches pi).",
    )
    start_angle: float = Field(
        0.4, gt=0, le=math.pi, description="Largest goal distance (rad) at the start of "
        "each stage (the yaw or extra rotation beyond a face_down quarter turn; for "
        "yaw_tilt the largest tilt, its yaw being any).",
    )
    angle_step: float = Field(
        0.2, gt=0, description="How much (rad) max_angle widens at each promotion."
    )
    min_angle: float = Field(
        0.2, ge=0, description="Smallest goal distance (rad); kept above the task's "
        "success_tolerance so that no goal is reached when it is drawn.",
    )
    promote_at: float = Field(
        0.6, gt=0, le=1, description="Share of goals reached, over the last `window` "
        "goals, at which max_angle widens (or, at pi, the next stage starts).",
    )
    demote_at: float | None = Field(
        None, ge=0, lt=1, description="Share of goals reached, over a full window, below "
        "which max_angle narrows by angle_step again (never below the stage's "
        "start_angle; stages are never left backwards). None: never narrows. With a lower "
        "promote_at it lets the curriculum track the policy instead of waiting at a bar.",
    )
    window: int = Field(
        256, gt=0, description="Goal outcomes (reached, or abandoned when an episode "
        "ended) the share is computed over; the window restarts after a promotion or "
        "demotion.",
    )
    yaw_direction: Literal["both", "positive"] = Field(
        "both", description="Which way yaw-stage goals lie from the object: 'both' (either "
        "side, at random) or 'positive' (always counter-clockwise seen from above, so "
        "that reaching one goal after another means turning steadily one way, a "
        "z-rotation curriculum as in Hora and MuJoCo Playground's LEAP z-rotation). "
        "Evaluation still sees the task's goals.",
    )
    tilt_heading: float | None = Field(
        None, ge=-math.pi, le=math.pi, description="Heading (rad, from the world's x "
        "axis toward its y axis) of the horizontal axis that tilt, roll and yaw_tilt "
        "goals turn about, within +-tilt_heading_spread of it or of the opposite heading "
        "(half the time each, so the object tips both ways across it). None: any "
        "heading. Aims a stage at the tilts a policy lacks (examples/benchmarks/"
        "tilt_axes.py measures which).",
    )
    tilt_heading_spread: float = Field(
        0.4, gt=0, le=math.pi / 2, description="Half-width (rad) of the headings drawn "
        "about tilt_heading (unused without it).",
    )
    start_tolerance: float | None = Field(
        None, gt=0, description="Success tolerance (rad) while training starts, looser "
        "than the task's success_tolerance; each promotion multiplies it by "
        "tolerance_decay until it reaches the task's (DeXtreme-style). Training rewards "
        "use it; evaluation, collection and the planner keep the task's. None: the "
        "task's tolerance throughout.",
    )
    task_goal_share: float = Field(
        0.0, ge=0, lt=1, description="Share of goals drawn from the task's own goal_mode "
        "(the paper's goals) instead of the curriculum's level, at random goal by goal: a "
        "mixture that keeps the task's goals in training while the near goals give "
        "practice at landing on one. Both kinds count toward promotion and are scored "
        "with the level's tolerance. 0: every goal is the curriculum's.",
    )
    tolerance_decay: float = Field(
        0.8, gt=0, lt=1, description="Factor on the training tolerance at each promotion "
        "(with start_tolerance).",
    )
    restarts: RestartOptions = Field(
        default_factory=RestartOptions, description="Episodes started from archived "
        "states of training itself (share 0: off). Needs enabled; for the task's own goals "
        "throughout, use stages [any] with start_angle pi.",
    )
    schedule: SimScheduleOptions = Field(
        default_factory=SimScheduleOptions, description="A simulator option stepped "
        "through values after the goal stages (option None: off). Needs enabled; for the "
        "task's own goals throughout, use stages [any] with start_angle pi.",
    )

    @classmethod
    def frozen(cls, stage: Stage, max_angle: float, min_angle: float) -> GoalCurriculumOptions:
        """One stage that never widens: every goal between ``min_angle`` and ``max_angle``
        for as long as it runs (for measuring a policy on a curriculum level)."""
        return cls(enabled=True, stages=[stage], start_angle=max_angle, min_angle=min_angle,
                   promote_at=1.0, window=10**9)

    @model_validator(mode="after")
    def _check(self) -> GoalCurriculumOptions:
        if self.min_angle >= self.start_angle:
            raise ValueError("curriculum.min_angle must be below start_angle")
        if self.demote_at is not None and self.demote_at >= self.promote_at:
            raise ValueError("curriculum.demote_at must be below promote_at")
        if self.schedule.option is not None and not self.enabled:
            raise ValueError("curriculum.schedule needs curriculum.enabled: true (stages "
                             "[any] with start_angle pi keeps the task's goals)")
        if self.restarts.share > 0 and not self.enabled:
            raise ValueError("curriculum.restarts.share needs curriculum.enabled: true "
                             "(stages [any] with start_angle pi keeps the task's goals)")
        if self.start_tolerance is not None and self.start_tolerance >= self.start_angle:
            raise ValueError("curriculum.start_tolerance must be below start_angle: a goal "
                             "within the tolerance would count as reached when drawn")
        return self


@dataclass(frozen=True)
class GoalLevel:
    """Where a curriculum stands: the goal family, the widest goal distance (rad) and,
    with a tolerance schedule, the success tolerance training uses now (``None``: the
    task's)."""

    stage: Stage
    max_angle: float
    min_angle: float
    tolerance: float | None = None
    #: yaw-stage goals: on either side (``"both"``) or counter-clockwise (``"positive"``)
    yaw_direction: str = "both"
    #: tilt, roll and yaw_tilt goals: the heading (rad) of their tilt axis (``None``: any)
    tilt_heading: float | None = None
    #: half-width (rad) of the headings drawn about ``tilt_heading``
    tilt_heading_spread: float = 0.4
    #: share of goals drawn from the task's own goal_mode instead of this level
    task_share: float = 0.0
    #: simulator options this level trains under (the schedule's: ``{}`` for the
    #: simulator's own), as ``((name, value), ...)``
    sim_options: tuple[tuple[str, float], ...] = ()
    #: the schedule's earlier values, as ``sim_options`` each, that a ``review_share`` of
    #: episodes runs on instead
    sim_review: tuple[tuple[tuple[str, float], ...], ...] = ()
    review_share: float = 0.0

    @property
    def goal_metric(self) -> Literal["tilt"] | None:
        """The task ``goal_metric`` this level is scored with: ``tilt`` for ``roll``,
        ``None`` (the task's own) for every other stage."""
        return "tilt" if self.stage == "roll" else None

    def to_json(self) -> dict[str, Any]:
        return {"stage": self.stage, "max_angle": self.max_angle, "min_angle": self.min_angle,
                "tolerance": self.tolerance, "yaw_direction": self.yaw_direction,
                "tilt_heading": self.tilt_heading,
                "tilt_heading_spread": self.tilt_heading_spread, "task_share": self.task_share,
                "sim_options": dict(self.sim_options),
                "sim_review": [dict(r) for r in self.sim_review],
                "review_share": self.review_share}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> GoalLevel:
        tol, heading = data.get("tolerance"), data.get("tilt_heading")
        return cls(str(data["stage"]), float(data["max_angle"]),  # type: ignore[arg-type]
                   float(data["min_angle"]), None if tol is None else float(tol),
                   str(data.get("yaw_direction", "both")),
                   None if heading is None else float(heading),
                   float(data.get("tilt_heading_spread", 0.4)),
                   float(data.get("task_share", 0.0)),
                   _pairs(data.get("sim_options") or {}),
                   tuple(_pairs(r) for r in data.get("sim_review") or []),
                   float(data.get("review_share", 0.0)))


def _pairs(options: dict[str, Any]) -> tuple[tuple[str, float], ...]:
    return tuple((str(k), float(v)) for k, v in options.items())


class GoalCurriculum:
    """The curriculum's progress, fed with goal outcomes.

    Args:
        options: the curriculum's settings.
    """

    def __init__(self, options: GoalCurriculumOptions, task_tolerance: float = 0.0) -> None:
        self.options = options
        self.stage_index = 0
        self.max_angle = options.start_angle
        #: the task's own tolerance: the schedule's floor
        self.task_tolerance = float(task_tolerance)
        self.tolerance: float | None = options.start_tolerance
        self.promotions = 0
        self.demotions = 0
        self._outcomes: deque[bool] = deque(maxlen=options.window)
        self.goals_seen = 0
        #: where the simulator-option schedule stands (an index into its values)
        self.schedule_index = 0
        self.schedule_promotions = 0
        self.schedule_demotions = 0
        self._schedule_outcomes: deque[bool] = deque(maxlen=options.schedule.window)

    @property
    def level(self) -> GoalLevel:
        """The goal family and distances now in force."""
        o = self.options
        return GoalLevel(o.stages[self.stage_index], self.max_angle, o.min_angle,
                         self.tolerance, o.yaw_direction, o.tilt_heading,
                         o.tilt_heading_spread, o.task_goal_share, self.sim_options,
                         self._sim_review, o.schedule.review_share)

    @property
    def sim_options(self) -> tuple[tuple[str, float], ...]:
        """The simulator option values training runs under now (the schedule's;
        empty without one)."""
        s = self.options.schedule
        if s.option is None:
            return ()
        return ((s.option, float(s.values[self.schedule_index])),)

    @property
    def _sim_review(self) -> tuple[tuple[tuple[str, float], ...], ...]:
        s = self.options.schedule
        if s.option is None or s.review_share <= 0:
            return ()
        return tuple(((s.option, float(v)),) for v in s.values[:self.schedule_index])

    @property
    def _goals_done(self) -> bool:
        """The goal stages are at their widest and the tolerance at the task's."""
        return self._widest and self.tolerance is None

    @property
    def finished(self) -> bool:
        """Whether nothing is left to change: the last stage is at its widest, the
        training tolerance (with a schedule) has reached the task's and the simulator
        option's schedule (with one that never goes back) has reached its last value."""
        s = self.options.schedule
        return self._goals_done and (s.option is None or (
            self.schedule_index == len(s.values) - 1 and s.demote_at is None))

    @property
    def schedule_share(self) -> float:
        """Share of the goals in the schedule's window that were reached (NaN when
        empty)."""
        if not self._schedule_outcomes:
            return math.nan
        return sum(self._schedule_outcomes) / len(self._schedule_outcomes)

    @property
    def _widest(self) -> bool:
        return (self.stage_index == len(self.options.stages) - 1
                and self.max_angle >= WIDEST)

    @property
    def success_share(self) -> float:
        """Share of the goals in the window that were reached (NaN when empty)."""
        if not self._outcomes:
            return math.nan
        return sum(self._outcomes) / len(self._outcomes)

    def record(self, reached: int, abandoned: int) -> bool:
        """Add goal outcomes; returns whether the level changed.

        Once the goal stages are done, the outcomes move the simulator-option schedule
        (where there is one). The caller leaves out goals of episodes that started under
        an earlier level's simulator options, so that the schedule's window measures
        the value in force.

        Args:
            reached: goals reached in the step(s) being recorded.
            abandoned: goals whose episode ended before they were reached.
        """
        outcomes = [True] * int(reached) + [False] * int(abandoned)
        self._outcomes.extend(outcomes)
        self.goals_seen += len(outcomes)
        o = self.options
        if self.finished:
            return False
        if self._goals_done:
            self._schedule_outcomes.extend(outcomes)
            return self._step_schedule()
        if len(self._outcomes) < o.window:
            return False
        if o.demote_at is not None and self.success_share < o.demote_at:
            if self.max_angle <= o.start_angle + 1e-9:  # already at the stage's start
                return False
            narrower = self.max_angle - o.angle_step
            self.max_angle = o.start_angle if narrower < o.start_angle + 1e-9 else narrower
            self.demotions += 1
            self._outcomes.clear()
            return True
        if self.success_share < o.promote_at:
            return False
        if self.tolerance is not None:  # tighten toward the task's tolerance
            tighter = self.tolerance * o.tolerance_decay
            self.tolerance = None if tighter <= self.task_tolerance + 1e-9 else tighter
        if not self._widest:  # at the widest only the tolerance had left to tighten
            if self.max_angle >= WIDEST:
                self.stage_index += 1
                self.max_angle = o.start_angle
            else:
                self.max_angle = min(math.pi, self.max_angle + o.angle_step)
        self.promotions += 1
        self._outcomes.clear()
        return True

    def _step_schedule(self) -> bool:
        """Move the simulator option a value on (or back) on a full window."""
        s = self.options.schedule
        if len(self._schedule_outcomes) < s.window:
            return False
        share = self.schedule_share
        if s.demote_at is not None and share < s.demote_at and self.schedule_index > 0:
            self.schedule_index -= 1
            self.schedule_demotions += 1
        elif share >= s.promote_at and self.schedule_index < len(s.values) - 1:
            self.schedule_index += 1
            self.schedule_promotions += 1
        else:
            return False
        self._schedule_outcomes.clear()
        return True

    def metrics(self) -> dict[str, float]:
        """Numbers for ``metrics.jsonl`` and the learning curve."""
        out = {"curriculum_stage": float(self.stage_index),
               "curriculum_max_angle": float(self.max_angle),
               "curriculum_goal_share": float(self.success_share)}
        if self.options.start_tolerance is not None:
            out["curriculum_tolerance"] = float(
                self.task_tolerance if self.tolerance is None else self.tolerance)
        for name, value in self.sim_options:
            out[f"curriculum_{name}"] = value
            out["curriculum_schedule_share"] = float(self.schedule_share)
        return out

    def state_dict(self) -> dict[str, Any]:
        """JSON-friendly state, for checkpoints."""
        return {"stage_index": self.stage_index, "max_angle": self.max_angle,
                "promotions": self.promotions, "demotions": self.demotions,
                "goals_seen": self.goals_seen, "tolerance": self.tolerance,
                "outcomes": [bool(v) for v in self._outcomes],
                "schedule_index": self.schedule_index,
                "schedule_promotions": self.schedule_promotions,
                "schedule_demotions": self.schedule_demotions,
                "schedule_outcomes": [bool(v) for v in self._schedule_outcomes]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`'s output."""
        stage = int(state["stage_index"])
        if not 0 <= stage < len(self.options.stages):
            raise ValueError(f"curriculum stage {stage} is not one of this run's "
                             f"{len(self.options.stages)} stages")
        self.stage_index = stage
        self.max_angle = float(state["max_angle"])
        self.promotions = int(state["promotions"])
        self.demotions = int(state.get("demotions", 0))
        self.goals_seen = int(state["goals_seen"])
        if "tolerance" in state:  # checkpoints before the tolerance schedule have none
            tol = state["tolerance"]
            self.tolerance = None if tol is None else float(tol)
        self._outcomes.clear()
        self._outcomes.extend(bool(v) for v in state["outcomes"])
        index = int(state.get("schedule_index", 0))  # none before the schedule existed
        values = self.options.schedule.values
        if index and not 0 <= index < len(values):
            raise ValueError(f"curriculum schedule value {index} is not one of this run's "
                             f"{len(values)} values")
        self.schedule_index = index
        self.schedule_promotions = int(state.get("schedule_promotions", 0))
        self.schedule_demotions = int(state.get("schedule_demotions", 0))
        self._schedule_outcomes.clear()
        self._schedule_outcomes.extend(bool(v) for v in state.get("schedule_outcomes", []))


# ---------------------------------------------------------------------- goal sampling

_Z = (0.0, 0.0, 1.0)


def _about(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    return quat.from_axis_angle(axis.reshape(1, 3), angle.reshape(1))[0]


def _horizontal_axis(level: GoalLevel, generator: torch.Generator | None) -> torch.Tensor:
    """A unit axis in the horizontal plane (float64): of uniform heading, or within
    ``tilt_heading_spread`` of the level's ``tilt_heading`` or of the opposite heading,
    each half of the time (one random draw either way)."""
    u = torch.rand(1, generator=generator, dtype=torch.float64)
    if level.tilt_heading is None:
        heading = 2.0 * math.pi * u
    else:
        flip = (u >= 0.5).to(torch.float64)
        within = 2.0 * torch.remainder(2.0 * u, 1.0) - 1.0
        heading = level.tilt_heading + within * level.tilt_heading_spread + math.pi * flip
    return torch.cat([torch.cos(heading), torch.sin(heading),
                      torch.zeros(1, dtype=torch.float64)])


def _signed_band(level: GoalLevel, generator: torch.Generator | None,
                 positive: bool = False) -> torch.Tensor:
    """An angle with ``min_angle <= |angle| <= max_angle``, uniform in magnitude, of a
    random sign (``positive``: always positive; the same random draws either way)."""
    u = torch.rand(2, generator=generator, dtype=torch.float64)
    hi = min(level.max_angle, math.pi)
    lo = min(level.min_angle, hi)
    magnitude = lo + u[0] * (hi - lo)
    return magnitude if positive else torch.where(u[1] < 0.5, -magnitude, magnitude)


def sample_goal_near(current: torch.Tensor, level: GoalLevel,
                     generator: torch.Generator | None = None) -> torch.Tensor:
    """One goal ``(x, y, z, w)`` for an object at orientation ``current`` ``[4]``.

    ``yaw``: ``rot_z(d) * current`` with ``min_angle <= |d| <= max_angle`` (``d > 0``
    with ``yaw_direction: positive``);
    ``tilt`` and ``roll``: ``rot_u(d) * current`` about a horizontal axis ``u`` of uniform
    heading;
    ``yaw_tilt``: ``rot_u(t) * rot_z(d) * current`` with ``|d| <= pi`` and
    ``0 <= t <= max_angle`` about a horizontal axis ``u`` of uniform heading;
    ``face_down``: a quarter turn about one of the object's two most nearly horizontal
    body axes (rolling a resting box onto a neighbouring face), then a yaw with
    ``|d| <= max_angle``;
    ``faces``: a uniform orientation whose tilt off a face (:func:`face_up`) is at most
    ``max_angle`` and which lies at least ``min_angle`` from ``current`` (the first such
    of 64 uniform draws; if none is, ``rot_u(t) * resting`` with ``t`` up to
    ``max_angle``): any face down and any yaw, whatever ``current`` is; exactly the
    paper's uniform goals once ``max_angle >= MAX_REST_TILT``;
    ``any``: ``rot_u(d) * current`` about a uniform axis ``u``; uniform on SO(3) once
    ``max_angle >= pi``. Angles are drawn in float64, the goal returned in float32.
    """
    cur = quat.normalize(current.to(torch.float64).reshape(4))
    z = torch.tensor(_Z, dtype=torch.float64)
    if level.stage == "yaw":
        rot = _about(z, _signed_band(level, generator, level.yaw_direction == "positive"))
    elif level.stage in ("tilt", "roll"):
        rot = _about(_horizontal_axis(level, generator), _signed_band(level, generator))
    elif level.stage == "yaw_tilt":
        u = torch.rand(2, generator=generator, dtype=torch.float64)
        yaw = _about(z, (2.0 * u[0] - 1.0) * math.pi)
        tilt = _about(_horizontal_axis(level, generator), u[1] * min(level.max_angle, math.pi))
        rot = quat.multiply(tilt, yaw)
    elif level.stage == "face_down":
        u = torch.rand(3, generator=generator, dtype=torch.float64)
        # roll over an edge: a quarter turn about one of the two most nearly horizontal
        # body axes (for a box resting on a face, its two horizontal axes)
        body = quat.rotate(cur.expand(3, 4), torch.eye(3, dtype=torch.float64))
        flattest = torch.argsort(body[:, 2].abs())[:2]
        axis = body[flattest[int(u[0] * 2) % 2]].clone()
        axis[2] = 0.0
        axis = axis / torch.linalg.vector_norm(axis).clamp_min(1e-12)
        turn = math.pi / 2 if float(u[1]) < 0.5 else -math.pi / 2
        quarter = _about(axis, torch.tensor(turn, dtype=torch.float64))
        yaw = (2.0 * u[2] - 1.0) * min(level.max_angle, math.pi)
        rot = quat.multiply(_about(z, yaw), quarter)
    elif level.stage == "faces":
        return _near_a_face(cur, level, generator)
    else:
        if level.max_angle >= math.pi:
            return quat.random_uniform(1, generator)[0]
        axis = torch.randn(3, generator=generator, dtype=torch.float64)
        axis = axis / torch.linalg.vector_norm(axis).clamp_min(1e-12)
        rot = _about(axis, _signed_band(level, generator))
    return quat.normalize(quat.multiply(rot, cur)).float()


def face_up(q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Which face of the bounding box points up at orientations ``q`` ``[..., 4]``, and
    how far the object is from resting on the opposite one.

    Returns:
        ``(face, tilt)``: ``face`` ``0..5`` is ``2 * k`` where body axis ``k`` (x, y, z)
        points up and ``2 * k + 1`` where it points down (the body axis nearest the
        vertical); ``tilt`` (rad) is the angle between that axis and the vertical: 0
        resting on a face, at most ``MAX_REST_TILT`` (a body diagonal vertical).
    """
    eye = torch.eye(3, dtype=q.dtype, device=q.device)
    lead = q.shape[:-1]
    up = quat.rotate(q[..., None, :].expand(*lead, 3, 4), eye.expand(*lead, 3, 3))[..., 2]
    best = up.abs().argmax(dim=-1)
    vertical = up.gather(-1, best[..., None])[..., 0]
    return best * 2 + (vertical < 0).long(), torch.acos(vertical.abs().clamp(max=1.0))


def _near_a_face(current: torch.Tensor, level: GoalLevel,
                 generator: torch.Generator | None, tries: int = 64) -> torch.Tensor:
    """The ``faces`` stage's goal for an object at ``current`` (float64 ``[4]``)."""
    draws = quat.random_uniform(tries, generator, dtype=torch.float64)
    ok = face_up(draws)[1] <= level.max_angle
    ok &= quat.rotation_distance(current.expand(tries, 4), draws) >= level.min_angle
    if bool(ok.any()):
        return draws[int(torch.nonzero(ok)[0])].float()
    u = torch.rand(1, generator=generator, dtype=torch.float64)
    tilt = _about(_horizontal_axis(level, generator), u[0] * min(level.max_angle, math.pi))
    return quat.normalize(quat.multiply(tilt, resting_orientation(generator).double())).float()


def resting_orientation(generator: torch.Generator | None = None) -> torch.Tensor:
    """An orientation whose body axes are aligned with the world's, under a random yaw.

    One of the 6 faces of the object's bounding box points down (each equally likely),
    then a uniform rotation about the vertical axis: a box resting on a face. ``[4]``.
    """
    u = torch.rand(2, generator=generator, dtype=torch.float64)
    face = int(u[0] * 6) % 6
    half = math.sqrt(0.5)
    # rotations taking body -z, +z, -x, +x, -y, +y onto world -z (the face on the palm)
    faces = ((0.0, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0), (0.0, half, 0.0, half),
             (0.0, -half, 0.0, half), (half, 0.0, 0.0, half), (-half, 0.0, 0.0, half))
    down = torch.tensor(faces[face], dtype=torch.float64)
    yaw = _about(torch.tensor(_Z, dtype=torch.float64), (2.0 * u[1] - 1.0) * math.pi)
    return quat.normalize(quat.multiply(yaw, down)).float()
