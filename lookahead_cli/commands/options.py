"""Command-line options declared once: built from the config fields they set.

:func:`field_option` makes a typer option from a pydantic field, so that its help is
the field's description and the default it shows is the field's default: the two
cannot disagree. :data:`FLAG_PATHS` is the one table of which config path a flag sets;
every command takes its flags' paths from it, so a shared flag (``--episodes``,
``--horizon``) sets the same field in every command. The flags of simulator options
(``--object``, ``--actuation``, ``--density``, ``--size`` of the hand simulators) are not
in it: each simulator declares its own (:attr:`SimulatorPlugin.shortcuts
<lookahead_cli.contracts.SimulatorPlugin.shortcuts>`), :func:`shortcut_option` makes
them, and they set ``sim.options.<field>``. The sweep commands' grid flags (``--object
A,B``, ``--density 0.5..32``, ``--horizon 1,2,5``) set the sweep's own grid fields,
:data:`GRID_PATHS` (a shortcut taken as a grid is a :class:`Grid`), and their executor
flags (``--executor``, ``--workers``, ``--address``, ``--retries``) the ``sweep`` section.
"""

from __future__ import annotations

import functools
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Optional

import typer
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from ..registry import Shortcut

#: The config path each single-value flag sets, in every command that takes it.
FLAG_PATHS: dict[str, str] = {
    "seed": "seed",
    "device": "device",
    "sim": "sim.name",
    "policy": "policy.name",
    "dynamics": "dynamics.name",
    "planner": "planner.name",
    "demos": "demos",
    "init_from": "init_from",
    "horizon": "planner.options.horizon",
    "trajectories": "planner.options.trajectories",
    "elites": "planner.options.elites",
    "epochs": "dynamics.options.max_epochs",
    "policy_run": "policy_run",
    "dynamics_run": "dynamics_run",
    "dataset": "dataset",
    "policy_object": "policy_object",
    "episodes": "episodes",
    "num_envs": "num_envs",
    "steps": "steps",
    "transitions": "transitions",
    "noise": "noise",
    "out": "out",
    "workers": "workers",
    "timing_steps": "timing_steps",
    "video": "video",
    "envs": "envs",
    "repeats": "repeats",
    "autocast": "autocast",
}

#: The config path of each grid flag of a sweep command (a list of values to sweep);
#: ``object``, ``density`` and ``size`` are shortcuts of the simulators that have them.
GRID_PATHS: dict[str, str] = {
    "object": "object",
    "density": "density",
    "size": "size",
    "horizon": "horizon",
    "trajectories": "trajectories",
    "elites": "elites",
}

#: (command's config model, config path, flag, note) of every option made by
#: :func:`field_option`, for the test that checks each against its field.
DECLARED: list[tuple[type[BaseModel], str, str, str]] = []


def flags(names: dict[str, Any], grid: tuple[str, ...] = ()) -> dict[str, Any]:
    """A command's flags as ``resolve()`` flags: ``{config path: value}``.

    Args:
        names: flag values by the flag's name (``num_envs`` for ``--num-envs``).
        grid: names that are a sweep's grid flags (:data:`GRID_PATHS`).
    """
    return {(GRID_PATHS if name in grid else FLAG_PATHS)[name]: value
            for name, value in names.items()}


def as_str(value: object) -> str | None:
    """A path flag as the string a config layer holds (``None``: not given)."""
    return None if value is None else str(value)


def field_of(model: type[BaseModel], path: str) -> FieldInfo:
    """The pydantic field at a dotted path of a config model (``planner.options.horizon``
    walks into the planner's options model, see :func:`options_model`)."""
    current: type[BaseModel] = model
    parts = path.split(".")
    for i, key in enumerate(parts):
        info = current.model_fields[key]
        if i == len(parts) - 1:
            return info
        nested = options_model(current, key) or info.annotation
        if not (isinstance(nested, type) and issubclass(nested, BaseModel)):
            raise KeyError(f"{'.'.join(parts[:i + 1])} has no sub-fields")
        current = nested
    raise KeyError(path)


def options_model(model: type[BaseModel], key: str) -> type[BaseModel] | None:
    """The options model of the core's own planner for ``planner.options`` (the only
    plugin options the core can name without loading a plugin)."""
    from ..config import PlannerChoice

    if key == "options" and issubclass(model, PlannerChoice):
        from ..planning.plugin import LookaheadOptions

        return LookaheadOptions
    return None


def default_text(info: FieldInfo) -> str:
    """How the option's help shows the field's default."""
    if info.default is PydanticUndefined or info.default is None:
        return ""
    value = info.default
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return ",".join(map(str, value))
    return str(value)


def help_of(info: FieldInfo, note: str = "") -> str:
    """The option's help: the field's description, a note, and the field's default."""
    text = (info.description or "").strip()
    if note:
        text = f"{text} {note}".strip()
    shown = default_text(info)
    return f"{text} [default: {shown}]" if shown else text


def field_option(model: type[BaseModel], path: str, flag: str, kind: Any = None,
                 note: str = "") -> Any:
    """A typer option (an ``Annotated`` type, default ``None``: not given) for the field
    at ``path`` of ``model``.

    Args:
        model: the command's config model.
        path: the field's config path (as in :data:`FLAG_PATHS`).
        flag: the option, e.g. ``--num-envs``.
        kind: the option's Python type (default: the field's; grids are ``str``).
        note: text after the field's description (e.g. what the flag picks).
    """
    info = field_of(model, path)
    DECLARED.append((model, path, flag, note))
    typ = kind if kind is not None else _scalar(info.annotation)
    return Annotated[Optional[typ], typer.Option(flag, help=help_of(info, note),
                                                 show_default=False)]


def _scalar(annotation: Any) -> Any:
    """``int | None`` -> ``int``, a ``Literal`` -> ``str``: the option's type."""
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return str
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _scalar(args[0]) if len(args) == 1 else str
    return annotation


#: How a shortcut's help ends on a command whose simulator options come from --sim (and
#: the config), and on one that lays them over a policy run's.
FROM_SIMULATOR = "Default: the simulator's."
FROM_POLICY_RUN = "Default: the policy run's, else the simulator's."


@dataclass(frozen=True)
class Grid:
    """A shortcut a sweep command takes as a grid of values: it sets the sweep config's
    field of :data:`GRID_PATHS` instead of ``sim.options``.

    Attributes:
        parse: ``parse(spec, flag) -> values`` (e.g. ``parse_grid``, ``parse_names``);
            raises a one-line ``UserError``.
        note: help text after the sweep field's description (the grid's forms).
    """

    parse: Callable[[str, str], list[Any]]
    note: str = ""


def shortcut_option(shortcut: Shortcut, default_note: str) -> Any:
    """A typer option (default ``None``: not given) for a simulator's shortcut flag: the
    field's description, the path it sets, the simulators that have it and where its
    default comes from (:data:`FROM_SIMULATOR` or :data:`FROM_POLICY_RUN`)."""
    text = (f"{shortcut.help.strip()} Sets {shortcut.path} (simulators: "
            f"{', '.join(shortcut.simulators)}). {default_note}").strip()
    return Annotated[Optional[shortcut.kind], typer.Option(shortcut.flag, help=text,
                                                           show_default=False)]


@functools.lru_cache(maxsize=64)
def grid_option(model: type[BaseModel], shortcut: Shortcut, note: str) -> Any:
    """A typer option for a shortcut taken as a grid: made by :func:`field_option` from
    the sweep config's field (:data:`GRID_PATHS`), its note naming the simulators."""
    sims = f"For simulators: {', '.join(shortcut.simulators)}."
    return field_option(model, GRID_PATHS[shortcut.name], shortcut.flag, kind=str,
                        note=f"{note} {sims}".strip())
