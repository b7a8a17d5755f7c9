"""Plugin discovery through Python entry points.

The registry lists entry points without importing them (so a broken plugin never breaks
``lookahead --help``) and imports only the one a command selects.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import dataclass
from importlib import metadata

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
