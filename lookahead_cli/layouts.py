"""State layouts as the core reads them: reserved component names, and layouts matched
by name.

A :class:`~lookahead_cli.contracts.StateLayout` names the components of a flat state.
Some names mean something to the core and to the built-in models (:data:`RESERVED`):
a plugin that uses one must give it the size and the meaning stated there, and a layout
that breaks a size rule is refused (:func:`check_reserved`).

Every artifact records its :class:`FullLayout` (state components with their sizes, goal
size, action size, simulator and task): datasets in their attributes, policy and model
runs in ``layout.json`` (:data:`LAYOUT_FILE`). Whatever puts two artifacts together
(collect, fit-dynamics, plan-eval, generalize, benchmark cost) compares their layouts
with :func:`require_match`, the one comparison, by name and size, never by size alone.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .contracts import StateLayout, Task
from .errors import UserError

if TYPE_CHECKING:
    from .artifacts import DynamicsRun, PolicyRun

#: File of a policy or model run that holds its :class:`FullLayout`.
LAYOUT_FILE = "layout.json"

#: Size rule of a reserved name: an ``int`` (that size), ``"action"`` (the action size),
#: ``"joint_pos"`` (the size of ``joint_pos``) or ``"any"`` (any size above 0).
SizeRule = int | str


@dataclass(frozen=True)
class Reserved:
    """A component name the core gives a meaning.

    Attributes:
        size: its size rule (see :data:`SizeRule`).
        meaning: what the component holds (units, order).
        triggers: what the core and the built-in models do with it.
    """

    size: SizeRule
    meaning: str
    triggers: str


#: The reserved component names, the one place they are declared (``docs/plugins.md``
#: prints this table).
RESERVED: dict[str, Reserved] = {
    "joint_pos": Reserved(
        "any", "joint positions (rad)",
        "MAE reported in rad; plotted by fit-dynamics; the `modular` model needs it, "
        "with `joint_vel` of the same size"),
    "joint_vel": Reserved(
        "joint_pos", "joint velocities (rad/s), one per joint of `joint_pos`",
        "MAE reported in rad/s; plotted; needed by the `modular` model"),
    "object_pos": Reserved(
        3, "object position (m), world frame",
        "MAE reported in m; plotted; the paper's error table"),
    "object_quat": Reserved(
        4, "object orientation, unit quaternion in (x, y, z, w) order (scalar last)",
        "the mlp/modular models put the next quaternion in the current one's hemisphere "
        "for their targets and renormalise their predictions; errors align its sign "
        "first (q and -q are one rotation) and add an orientation error in rad "
        "(`orientation_rad`); plotted"),
    "object_linvel": Reserved(
        3, "object linear velocity (m/s)", "MAE reported in m/s; plotted"),
    "object_angvel": Reserved(
        3, "object angular velocity (rad/s)", "MAE reported in rad/s; plotted"),
    "prev_action": Reserved(
        "action", "the action of the step that led to this state, in [-1, 1]",
        "models copy the action into it instead of predicting it; left out of the RMSE "
        "and the MAE; the no-change baseline copies the action into it too"),
    "servo_setpoint": Reserved(
        "action", "the position servos' setpoints (rad), one per action, in action order: "
        "what the actuators hold (task option include_setpoints)",
        "left out of observations; predicted by models like any component; the MuJoCo "
        "oracle loads it instead of guessing the setpoints"),
}


def _rule_size(rule: SizeRule, sizes: dict[str, int], action_size: int | None) -> int | None:
    if isinstance(rule, int):
        return rule
    if rule == "action":
        return action_size
    if rule == "any":
        return None
    return sizes.get(rule)


def check_reserved(layout: StateLayout, action_size: int | None, label: str) -> None:
    """Refuse a layout that repeats a name, has an empty component, or gives a reserved
    name another size than :data:`RESERVED` states.

    Args:
        layout: the layout a plugin declares.
        action_size: the task's action size (``None``: ``prev_action`` not checked).
        label: how the error names the plugin.

    Raises:
        UserError: one line naming the plugin, the component and both sizes.
    """
    names = [name for name, _ in layout.components]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise UserError(f"{label} declares a state layout that repeats "
                        f"{', '.join(repeated)}: {layout.describe()}")
    sizes = dict(layout.components)
    for name, size in layout.components:
        if int(size) <= 0:
            raise UserError(f"{label} declares state component {name} of size {size}; "
                            "every component has at least one value")
        reserved = RESERVED.get(name)
        if reserved is None:
            continue
        want = _rule_size(reserved.size, sizes, action_size)
        if want is not None and int(size) != int(want):
            why = {"action": "the action size", "joint_pos": "the size of joint_pos"}.get(
                str(reserved.size), "reserved")
            raise UserError(
                f"{label} declares {name}[{size}], but {name} is a reserved name of size "
                f"{want} ({why}: {reserved.meaning}); rename the component or give it "
                f"{want} values")


# --------------------------------------------------------------------------- full layout


@dataclass(frozen=True)
class FullLayout:
    """Everything two artifacts must share to be used together.

    Attributes:
        state: the state components, by name and size.
        action_size: length of an action (``None``: not known, not compared).
        goal_size: length of a goal (``None``: not known, not compared).
        simulator: the simulator plugin it came from (shown, not compared: two backends
            of one hand share their layout).
        task: the task's class (shown, not compared).
    """

    state: StateLayout
    action_size: int | None = None
    goal_size: int | None = None
    simulator: str | None = None
    task: str | None = None

    @classmethod
    def of_task(cls, task: Task, simulator: str | None = None) -> FullLayout:
        """The layout of a simulator's task."""
        return cls(task.layout, int(task.action_size), int(task.goal_size), simulator,
                   type(task).__name__)

    @classmethod
    def from_attrs(cls, attrs: dict[str, Any]) -> FullLayout:
        """The layout a dataset's attributes record (``layout``, ``action_size``,
        ``goal_size``, ``simulator``, ``task_class``)."""
        return cls(StateLayout.from_dict(attrs["layout"]), _int(attrs.get("action_size")),
                   _int(attrs.get("goal_size")), _str(attrs.get("simulator")),
                   _str(attrs.get("task_class")))

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly: ``layout`` (as :meth:`StateLayout.to_dict`), sizes, names."""
        return {"layout": self.state.to_dict(), "action_size": self.action_size,
                "goal_size": self.goal_size, "simulator": self.simulator,
                "task_class": self.task}

    def describe(self) -> str:
        """One line: components, sizes, simulator and task."""
        parts = [f"state {self.state.describe()}"]
        if self.action_size is not None:
            parts.append(f"action {self.action_size}")
        if self.goal_size is not None:
            parts.append(f"goal {self.goal_size}")
        origin = ", ".join(x for x in (f"simulator {self.simulator}" if self.simulator else "",
                                       f"task {self.task}" if self.task else "") if x)
        return "; ".join(parts) + (f" ({origin})" if origin else "")


def _int(value: Any) -> int | None:
    return None if value is None else int(value)


def _str(value: Any) -> str | None:
    return value if isinstance(value, str) and value else None


def differences(a: FullLayout, b: FullLayout) -> list[str]:
    """What differs between two layouts (empty: they match). Sizes unknown on either
    side are not compared; simulator and task names never are."""
    out: list[str] = []
    if tuple(a.state.components) != tuple(b.state.components):
        if a.state.size == b.state.size:
            out.append("state components (same size, other names or order)")
        else:
            out.append("state components")
    for what, x, y in (("action size", a.action_size, b.action_size),
                       ("goal size", a.goal_size, b.goal_size)):
        if x is not None and y is not None and int(x) != int(y):
            out.append(what)
    return out


def require_match(expected: FullLayout, got: FullLayout, expected_what: str,
                  got_what: str) -> None:
    """Refuse two layouts that differ by name, size or order, showing both in one line.

    The one comparison of layouts in the core.

    Args:
        expected: the layout of what is used (a simulator's task, a model).
        got: the layout of what is offered to it (a dataset, a model run, a policy run).
        expected_what: what ``expected`` belongs to, e.g. ``"simulator 'pybullet'"``.
        got_what: what ``got`` belongs to, e.g. ``"dataset cube.h5"``.

    Raises:
        UserError: if they differ.
    """
    diff = differences(expected, got)
    if diff:
        raise UserError(f"layout of {got_what} differs from the layout of {expected_what} "
                        f"({' and '.join(diff)}): {got.describe()} vs {expected.describe()}")


def embedding(old: StateLayout, new: StateLayout) -> list[int | None]:
    """Where each entry of ``new`` lies in ``old``, components matched by name: for each
    index of ``new``, the index of ``old`` it continues, or ``None`` where ``new`` has an
    entry ``old`` lacks (a component only ``new`` has, or the tail of one that grew).

    This is how trained networks are carried onto a layout that gained entries (a joint
    actuated on top of the old ones, appended to ``joint_pos``, ``joint_vel`` and
    ``prev_action``); order may differ, entries may be added, none may be lost.

    Raises:
        UserError: a component of ``old`` is missing from ``new`` or smaller there.
    """
    where = old.slices()
    sizes = dict(new.components)
    for name, size in old.components:
        if sizes.get(name, 0) < size:
            raise UserError(f"layout component {name}[{size}] is missing from or smaller in "
                            f"the new layout ({new.describe()})")
    out: list[int | None] = []
    for name, size in new.components:
        start = where[name].start if name in where else 0
        kept = where[name].stop - start if name in where else 0
        out += [start + i if i < kept else None for i in range(size)]
    return out


def require_runs_match(task: Task, simulator: str, policy_run: PolicyRun | None = None,
                       dynamics_run: DynamicsRun | None = None) -> None:
    """Refuse a policy run or a model run whose recorded layout differs from the task of
    the simulator they are used with (one line each, both layouts shown).

    Raises:
        UserError: the first mismatch.
    """
    sim = FullLayout.of_task(task, simulator)
    for kind, run in (("policy run", policy_run), ("dynamics run", dynamics_run)):
        if run is not None and run.layout is not None:
            require_match(sim, run.layout, f"simulator '{simulator}'", f"{kind} {run.path}")


# --------------------------------------------------------------------------- run files


def write_run_layout(run_dir: Path, layout: FullLayout) -> Path:
    """Record ``layout`` in a run directory (``layout.json``, written atomically)."""
    from .runs import atomic_write_json

    path = Path(run_dir) / LAYOUT_FILE
    atomic_write_json(path, layout.to_dict())
    return path


def read_run_layout(run_dir: Path) -> FullLayout | None:
    """The layout a run recorded (``None``: a run from before layouts were recorded).

    Raises:
        UserError: a ``layout.json`` that cannot be read.
    """
    path = Path(run_dir) / LAYOUT_FILE
    if not path.is_file():
        return None
    try:
        return FullLayout.from_attrs(json.loads(path.read_text()))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"{path} is not a layout record: {exc}") from exc
