"""Plugin discovery through Python entry points.

The registry lists entry points without importing them (so a broken plugin never breaks
``lookahead --help``) and imports only the one a command selects.
"""

from __future__ import annotations

import functools
import sys
import types
import typing
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from .contracts import API_VERSION, GROUPS, PluginFactory
from .errors import UserError


@dataclass(frozen=True)
class PluginEntry:
    """One registered plugin, as its entry point describes it (nothing imported).

    Attributes:
        kind: ``simulator``, ``policy``, ``dynamics`` or ``planner``.
        name: the entry-point name users select it by.
        target: ``module:attribute`` the entry point names.
        distribution: the distribution that registers it.
        version: that distribution's version.
        entry_point: the entry point itself (``None`` for an entry made by hand).
    """

    kind: str
    name: str
    target: str
    distribution: str
    version: str
    entry_point: metadata.EntryPoint | None

    @property
    def group(self) -> str:
        return GROUPS[self.kind]

    @property
    def label(self) -> str:
        return f"{self.kind} plugin '{self.name}' ({self.distribution} {self.version})"


def _kind_of(name_or_group: str) -> str:
    if name_or_group in GROUPS:
        return name_or_group
    for kind, group in GROUPS.items():
        if group == name_or_group:
            return kind
    raise ValueError(f"unknown plugin kind {name_or_group!r}")


def _entries(kind: str) -> list[PluginEntry]:
    return list(_entries_cached(kind, tuple(sys.path)))


@functools.lru_cache(maxsize=64)
def _entries_cached(kind: str, path: tuple[str, ...]) -> tuple[PluginEntry, ...]:
    """Entries of one kind, read once per ``sys.path`` (reading metadata is slow)."""
    group = GROUPS[kind]
    found: dict[tuple[str, str], PluginEntry] = {}
    for dist in metadata.distributions():
        dist_name = dist.metadata["Name"] or "?"
        for ep in dist.entry_points:
            if ep.group != group:
                continue
            key = (ep.name, dist_name)
            # The same distribution can appear twice on sys.path (e.g. an editable
            # install seen through two paths); count it once.
            found.setdefault(
                key,
                PluginEntry(kind, ep.name, ep.value, dist_name, dist.version or "?", ep),
            )
    return tuple(sorted(found.values(), key=lambda e: (e.name, e.distribution)))


def list_plugins(kind: str | None = None) -> list[PluginEntry]:
    """Every registered plugin (of one kind, if given), without importing any."""
    kinds = [_kind_of(kind)] if kind else list(GROUPS)
    out: list[PluginEntry] = []
    for k in kinds:
        out.extend(_entries(k))
    return out


def find(kind: str, name: str) -> PluginEntry:
    """The entry of plugin ``name`` of ``kind``.

    Raises:
        UserError: unknown name (lists the available ones), or two distributions
            registering the same name (names both).
    """
    kind = _kind_of(kind)
    entries = _entries(kind)
    matches = [e for e in entries if e.name == name]
    if not matches:
        available = ", ".join(sorted({e.name for e in entries})) or "none installed"
        raise UserError(f"unknown {kind} plugin '{name}'; available: {available}")
    if len(matches) > 1:
        who = " and ".join(f"{e.distribution} {e.version} ({e.target})" for e in matches)
        raise UserError(
            f"{kind} plugin name '{name}' is registered twice, by {who}; "
            "uninstall one of them"
        )
    return matches[0]


def check_api_version(entry: PluginEntry, declared: str) -> None:
    """Refuse a plugin built for another major version of the plugin API."""
    mine = API_VERSION.split(".")[0]
    theirs = str(declared).split(".")[0]
    if mine != theirs:
        raise UserError(
            f"{entry.label} was built for plugin API {declared}, "
            f"but this lookahead speaks plugin API {API_VERSION}"
        )


def load(kind: str, name: str) -> PluginFactory:
    """Import plugin ``name`` and return an instance of its factory.

    Raises:
        UserError: unknown or duplicate name, an import that fails (names the
            distribution, version and cause), a factory of the wrong type, or a
            plugin API major version that differs from the core's.
    """
    entry = find(kind, name)
    if entry.entry_point is None:
        raise UserError(f"{entry.label} has no entry point to load {entry.target} from")
    try:
        obj = entry.entry_point.load()
    except Exception as exc:  # noqa: BLE001 - any import failure becomes one line
        raise UserError(
            f"{entry.label} failed to import {entry.target}: {type(exc).__name__}: {exc}"
        ) from exc
    try:
        factory = obj() if isinstance(obj, type) else obj
    except Exception as exc:  # noqa: BLE001
        raise UserError(
            f"{entry.label} failed to start: {type(exc).__name__}: {exc}"
        ) from exc
    from . import contracts

    base = {
        "simulator": contracts.SimulatorPlugin,
        "policy": contracts.PolicyPlugin,
        "dynamics": contracts.DynamicsPlugin,
        "planner": contracts.PlannerPlugin,
    }[kind]
    if not isinstance(factory, base):
        raise UserError(
            f"{entry.label}: {entry.target} is not a {base.__name__} "
            f"(got {type(factory).__name__})"
        )
    check_api_version(entry, factory.api_version)
    factory.plugin_label = entry.label  # names the plugin in boundary errors
    return factory


def describe(entry: PluginEntry) -> tuple[str, str]:
    """``(summary, status)`` of a plugin for the plugin table.

    Imports that one plugin; a plugin that fails gives its error as the status, so one
    broken plugin never hides the others.
    """
    try:
        factory = load(entry.kind, entry.name)
    except UserError as exc:
        return "", f"error: {exc}"
    return factory.summary or "", "ok"


# --------------------------------------------------------------------------- shortcuts


@dataclass(frozen=True)
class Shortcut:
    """A flag of the commands that sets one simulator option, as the installed simulators
    that declare it (:attr:`~lookahead_cli.contracts.SimulatorPlugin.shortcuts`) describe it.

    Attributes:
        name: the option's field name (``object``), which is also the flag's
            (``--object``; an underscore becomes a dash).
        kind: the flag's type: ``str``, ``int``, ``float`` or ``bool`` (``str`` where two
            simulators type the field differently; the selected one validates).
        help: the field's description (of the first simulator, by name, that declares it).
        simulators: the simulators that declare it, by name.
    """

    name: str
    kind: type
    help: str
    simulators: tuple[str, ...]

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    @property
    def path(self) -> str:
        """The config path the flag sets."""
        return f"sim.options.{self.name}"


def shortcuts() -> list[Shortcut]:
    """The shortcut flags of the installed simulators, the union by name.

    Imports each simulator's entry-point module (not its engine) to read its factory
    class; a plugin that fails to import, or that declares a shortcut
    :func:`shortcut_problems` refuses, adds none (``lookahead check sim NAME`` says why).
    """
    return list(_shortcuts_cached(tuple(sys.path)))


@functools.lru_cache(maxsize=16)
def _shortcuts_cached(path: tuple[str, ...]) -> tuple[Shortcut, ...]:
    from .contracts import SimulatorPlugin

    found: dict[str, list[tuple[str, type, str]]] = {}
    for entry in _entries("simulator"):
        if entry.entry_point is None:
            continue
        try:
            obj = entry.entry_point.load()
        except Exception:  # noqa: BLE001 - its error shows when it is selected
            continue
        cls = obj if isinstance(obj, type) else type(obj)
        if not issubclass(cls, SimulatorPlugin) or shortcut_problems(cls):
            continue
        for name in cls.shortcuts:
            info = cls.Options.model_fields[name]
            kind = _flag_type(info.annotation)
            found.setdefault(name, []).append((entry.name, kind, info.description or ""))
    out = []
    for name, decls in found.items():
        kinds = {kind for _, kind, _ in decls}
        out.append(Shortcut(name, kinds.pop() if len(kinds) == 1 else str, decls[0][2],
                            tuple(sim for sim, _, _ in decls)))
    return tuple(out)


def shortcut_problems(factory: type) -> list[str]:
    """What is wrong with a simulator factory's ``shortcuts`` (empty: nothing).

    Each must name a top-level field of its ``Options``, with a description, of a type a
    flag can take (``str``, ``int``, ``float``, ``bool``, a ``Literal`` of one of them,
    or one of these or ``None``), once.
    """
    from .contracts import SimulatorPlugin

    if not issubclass(factory, SimulatorPlugin):
        return [f"{factory.__name__} is not a SimulatorPlugin"]
    declared = factory.shortcuts
    if not isinstance(declared, tuple) or not all(isinstance(n, str) for n in declared):
        return [f"shortcuts must be a tuple of field names, got {declared!r}"]
    fields = factory.Options.model_fields
    problems = []
    for name in declared:
        if not name.isidentifier() or name != name.lower():
            problems.append(f"shortcut {name!r} is not a lower-case field name")
        elif name not in fields:
            problems.append(f"shortcut {name!r} is not a field of "
                            f"{factory.Options.__name__} ({', '.join(fields)})")
        elif _flag_type(fields[name].annotation) is None:
            problems.append(f"shortcut {name!r}: a flag cannot take its type "
                            f"{fields[name].annotation}")
        elif not (fields[name].description or "").strip():
            problems.append(f"shortcut {name!r}: its field has no description (the "
                            "flag's help)")
    if len(set(declared)) < len(declared):
        problems.append(f"shortcuts {declared!r} name a field twice")
    return problems


def _flag_type(annotation: Any) -> type | None:
    """The flag type of a field's annotation (``None``: not one a flag can take)."""
    if annotation in (str, int, float, bool):
        return annotation
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        kinds = {type(a) for a in args}
        return kinds.pop() if len(kinds) == 1 and kinds <= {str, int} else None
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        return _flag_type(rest[0]) if len(rest) == 1 else None
    return None
