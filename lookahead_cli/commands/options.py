"""Command-line options declared once: built from the config fields they set.

:func:`field_option` makes a typer option from a pydantic field, so that its help is
the field's description and the default it shows is the field's default: the two
cannot disagree. :data:`FLAG_PATHS` is the one table of which config path a flag sets;
every command takes its flags' paths from it, so a shared flag (``--actuation``,
``--object``, ``--episodes``) sets the same field in every command. The sweep
commands' grid flags (``--object A,B``, ``--density 0.5..32``, ``--horizon 1,2,5``)
set the sweep's own grid fields, :data:`GRID_PATHS`, and their executor flags
(``--executor``, ``--workers``, ``--address``, ``--retries``) the ``sweep`` section.
"""

from __future__ import annotations

import types
import typing
from typing import Annotated, Any, Optional

import typer
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

#: The config path each single-value flag sets, in every command that takes it.
FLAG_PATHS: dict[str, str] = {
    "seed": "seed",
    "device": "device",
    "sim": "sim.name",
    "policy": "policy.name",
    "dynamics": "dynamics.name",
    "planner": "planner.name",
    "object": "sim.options.object",
    "actuation": "sim.options.actuation",
    "density": "sim.options.density",
    "size": "sim.options.size",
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

#: The config path of each grid flag of a sweep command (a list of values to sweep).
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
