"""Typed, layered configuration.

Layers, later wins: the command's defaults, then each ``--config FILE`` (YAML,
deep-merged in order), then each ``--set path.to.field=value``, then the command's own
flags (``--object``, ``--steps``, ...). A flag and a ``--set`` that give the same field
different values are an error rather than a silent override.

Every command has one pydantic model (a subclass of :class:`CommandConfig`); plugin
choices inside it (:class:`PluginChoice`) carry a name and that plugin's options, which
are validated against the plugin's own options model once the plugin is loaded.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from . import registry
from .errors import UserError


class Options(BaseModel):
    """Base of every options and config model: unknown fields are errors."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class PluginChoice(Options):
    """A plugin selected by name, with its options (validated by the plugin)."""

    kind: ClassVar[str] = ""
    name: str = Field(description="Entry-point name of the plugin.")
    options: dict[str, Any] = Field(
        default_factory=dict, description="The plugin's options; see `lookahead plugins NAME`."
    )


class SimulatorChoice(PluginChoice):
    kind: ClassVar[str] = "simulator"
    name: str = Field("pybullet", description="Simulator plugin (group lookahead.simulators).")


class PolicyChoice(PluginChoice):
    kind: ClassVar[str] = "policy"
    name: str = Field("ppo", description="Policy plugin (group lookahead.policies).")


class DynamicsChoice(PluginChoice):
    kind: ClassVar[str] = "dynamics"
    name: str = Field("mlp", description="Dynamics-model plugin (group lookahead.dynamics).")


class PlannerChoice(PluginChoice):
    kind: ClassVar[str] = "planner"
    name: str = Field("lookahead", description="Planner plugin (group lookahead.planners).")


class CommandConfig(Options):
    """Fields every command shares."""

    seed: int = Field(0, description="Seed for torch, numpy and the simulator.")
    device: Literal["auto", "cpu", "cuda"] = Field(
        "auto", description="Torch device: auto picks cuda when available, else cpu."
    )


# --------------------------------------------------------------------------- layering


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` merged into a copy of ``base``; nested dicts merge, the rest replaces."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def read_yaml(path: Path) -> dict[str, Any]:
    """A YAML config file as a dict.

    Raises:
        UserError: missing file, bad YAML, or a top level that is not a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"config file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        raise UserError(f"config file {path} is not valid YAML{at}") from exc
    if not isinstance(data, dict):
        raise UserError(f"config file {path} must hold a mapping at its top level")
    return data


def parse_set(item: str) -> tuple[list[str], Any]:
    """``"a.b.c=value"`` as ``(["a", "b", "c"], value)``; the value is a YAML scalar."""
    if "=" not in item:
        raise UserError(f"--set {item!r}: expected path.to.field=value")
    path, _, text = item.partition("=")
    parts = [p for p in path.strip().split(".")]
    if not all(parts):
        raise UserError(f"--set {item!r}: empty name in path {path!r}")
    try:
        value = yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError:
        value = text
    return parts, value


def nest(parts: list[str], value: Any) -> dict[str, Any]:
    out: Any = value
    for key in reversed(parts):
        out = {key: out}
    return out


def _model_fields(model: type[BaseModel]) -> dict[str, Any]:
    return model.model_fields


def check_path(model: type[BaseModel], parts: list[str], source: str) -> None:
    """Refuse a ``--set`` path that names no field of the config model.

    Paths below a plugin's ``options`` are checked later, against the plugin's own
    options model, once the plugin is known.
    """
    current: Any = model
    for i, key in enumerate(parts):
        fields = _model_fields(current)
        if key not in fields:
            where = ".".join(parts[:i]) or "the config"
            known = ", ".join(fields)
            raise UserError(
                f"{source}: unknown field '{'.'.join(parts)}' ({where} has: {known})"
            )
        annotation = fields[key].annotation
        if isinstance(current, type) and issubclass(current, PluginChoice) and key == "options":
            return
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            current = annotation
        else:
            if i != len(parts) - 1:
                raise UserError(f"{source}: '{'.'.join(parts[: i + 1])}' has no sub-fields")
            return


def format_validation_error(exc: ValidationError, prefix: str = "") -> str:
    """The first error of a pydantic validation as ``field: value: reason``."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in (prefix.split(".") if prefix else []) + list(err["loc"]))
    value = err.get("input")
    if err["type"] == "extra_forbidden":
        return f"{loc}: unknown field"
    if err["type"] == "missing":
        return f"{loc}: required field is missing"
    if isinstance(value, dict):  # a model's own check: the reason says what is wrong
        return f"{loc}: {err['msg']}"
    return f"{loc}: {value!r}: {err['msg']}"


@dataclass
class Resolved:
    """A validated command config and the plugins it selects.

    Attributes:
        config: the validated command config; every plugin choice's ``options`` is the
            plugin's full options (defaults filled in) as a dict.
        plugins: for each plugin-choice field name, ``(entry, factory, options)``.
    """

    config: Any
    plugins: dict[str, tuple[registry.PluginEntry, Any, BaseModel]] = field(default_factory=dict)

    def factory(self, name: str) -> Any:
        return self.plugins[name][1]

    def options(self, name: str) -> Any:
        return self.plugins[name][2]

    def entry(self, name: str) -> registry.PluginEntry:
        return self.plugins[name][0]


def resolve(
    model: type[CommandConfig],
    config_files: list[Path] | None = None,
    sets: list[str] | None = None,
    flags: dict[str, Any] | None = None,
    load_plugins: bool = True,
) -> Resolved:
    """Build a command's config from its layers and validate it.

    Args:
        model: the command's config model.
        config_files: YAML files, merged in order.
        sets: ``--set path=value`` items, applied in order.
        flags: the command's own flags as ``{"dotted.path": value}``; ``None`` values
            (flags not given) are skipped.
        load_plugins: load each selected plugin and validate its options.

    Raises:
        UserError: for any file, path or value that fails; the message names it.
    """
    raw: dict[str, Any] = {}
    for path in config_files or []:
        raw = deep_merge(raw, read_yaml(path))
    set_paths: dict[str, Any] = {}
    for item in sets or []:
        parts, value = parse_set(item)
        check_path(model, parts, f"--set {'.'.join(parts)}")
        raw = deep_merge(raw, nest(parts, value))
        set_paths[".".join(parts)] = value
    for dotted, value in (flags or {}).items():
        if value is None:
            continue
        parts = dotted.split(".")
        if dotted in set_paths and set_paths[dotted] != value:
            raise UserError(
                f"--set {dotted}={set_paths[dotted]!r} conflicts with the flag that sets "
                f"{dotted}={value!r}; give one of them"
            )
        raw = deep_merge(raw, nest(parts, value))
    try:
        cfg = model.model_validate(raw)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc)) from exc
    resolved = Resolved(cfg)
    if load_plugins:
        for name in type(cfg).model_fields:
            choice = getattr(cfg, name)
            if isinstance(choice, PluginChoice):
                resolved.plugins[name] = load_choice(choice, prefix=name)
    return resolved


def load_choice(
    choice: PluginChoice, prefix: str
) -> tuple[registry.PluginEntry, Any, BaseModel]:
    """Load the plugin a choice names and validate its options (filling defaults in)."""
    entry = registry.find(choice.kind, choice.name)
    factory = registry.load(choice.kind, choice.name)
    return entry, factory, validate_options(factory, choice, prefix)


def validate_options(factory: Any, choice: PluginChoice, prefix: str) -> BaseModel:
    """The plugin's options of ``choice`` validated, defaults filled into ``choice``.

    Raises:
        UserError: options that fail validation (``<prefix>.options.<field>: ...``).
    """
    try:
        options = factory.Options.model_validate(choice.options)
    except ValidationError as exc:
        message = format_validation_error(exc, prefix=f"{prefix}.options")
        err = exc.errors()[0]
        if err["type"] == "extra_forbidden":
            where, known = _fields_at(factory.Options, list(err["loc"])[:-1])
            message += f" ({'.'.join([prefix, 'options', *where])} has: {known})"
        raise UserError(message) from exc
    choice.options = options.model_dump(mode="json")
    return options


def _fields_at(model: type[BaseModel], loc: list[Any]) -> tuple[list[str], str]:
    """The path walked and the field names of the options model at ``loc`` (as deep as
    nested models go), for an unknown-field error."""
    walked: list[str] = []
    for key in loc:
        info = model.model_fields.get(str(key))
        if info is None or not (isinstance(info.annotation, type)
                                and issubclass(info.annotation, BaseModel)):
            break
        model = info.annotation
        walked.append(str(key))
    return walked, ", ".join(model.model_fields) or "no fields"


# --------------------------------------------------------------- a trained run's config


class SimOverride(SimulatorChoice):
    """Simulator settings laid over a trained run's (what is given here wins)."""

    name: str | None = Field(None, description="Simulator plugin (default: the policy "
                             "run's simulator; pybullet without one).")


def lay_sim_over(trained: SimulatorChoice | None, user: SimOverride) -> SimOverride:
    """The user's simulator settings laid over a trained run's: the one way to do it.

    The simulator is the user's when named, else the trained run's (else the default);
    its options are the trained run's deep-merged with the user's. On another simulator
    (sim-to-sim: a policy trained on one backend played on another) only the trained
    options that the other simulator also declares carry over (the object, the hand, the
    task...), so the policy meets the task it was trained on; the rest of the physics is
    the other simulator's defaults.
    """
    default = SimulatorChoice.model_fields["name"].default
    name = user.name or (trained.name if trained is not None else default)
    if trained is None:
        base: dict[str, Any] = {}
    elif trained.name == name:
        base = dict(trained.options)
    else:
        base = _declared_by(name, trained.options)
    return SimOverride(name=name, options=deep_merge(base, user.options))


def _declared_by(simulator: str, options: dict[str, Any]) -> dict[str, Any]:
    """The entries of ``options`` that ``simulator``'s options model declares (none when
    that plugin does not load: resolving it later says why, in one line)."""
    try:
        fields = registry.load("simulator", simulator).Options.model_fields
    except UserError:
        return {}
    return {k: copy.deepcopy(v) for k, v in options.items() if k in fields}


def dump_yaml(cfg: BaseModel) -> str:
    """The resolved config as YAML (the form saved in every run directory)."""
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
