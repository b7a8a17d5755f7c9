"""``lookahead plugins``: the plugin table, and one plugin's options."""

from __future__ import annotations

from typing import Annotated, Any, Optional

import typer
from pydantic import BaseModel
from pydantic_core import PydanticUndefined
from rich.table import Table

from .. import registry
from ..contracts import GROUPS
from .common import DebugOpt, JsonOpt, out_console, session_from


def option_rows(model: type[BaseModel], prefix: str = "") -> list[dict[str, Any]]:
    """One row per option of an options model (nested models flattened with dots)."""
    rows = []
    for name, info in model.model_fields.items():
        ann = info.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            rows.extend(option_rows(ann, f"{prefix}{name}."))
            continue
        if info.default is not PydanticUndefined:
            default = info.default
        elif info.default_factory is not None:
            default = info.default_factory()
        else:
            default = "(required)"
        type_name = getattr(ann, "__name__", None) or str(ann).replace("typing.", "")
        rows.append(
            {
                "option": f"{prefix}{name}",
                "type": type_name,
                "default": default,
                "description": info.description or "",
            }
        )
    return rows


def plugins(
    name: Annotated[
        Optional[str], typer.Argument(help="Show this plugin's options instead of the table.")
    ] = None,
    kind: Annotated[
        Optional[str],
        typer.Option("--kind", help="Only this kind: simulator, policy, dynamics, planner."),
    ] = None,
    json_out: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """List every registered plugin, or show one plugin's options.

    The table imports each plugin to read its summary; a plugin that fails to import
    shows its error in its own row and the others are unaffected.
    """
    session = session_from("plugins", json_out=json_out, debug=debug)
    with session.guard():
        if kind is not None and kind not in GROUPS:
            from ..errors import UserError

            raise UserError(f"--kind {kind!r}: expected one of {', '.join(GROUPS)}")
        if name is None:
            _table(kind, session)
        else:
            _one(name, kind, session)


def _table(kind: str | None, session: Any) -> None:
    rows = []
    for entry in registry.list_plugins(kind):
        summary, status = registry.describe(entry)
        rows.append(
            {
                "group": entry.group,
                "name": entry.name,
                "distribution": entry.distribution,
                "version": entry.version,
                "summary": summary,
                "status": status,
            }
        )
    if session.json_out:
        session.finish(None, {"plugins": rows})
        return
    table = Table(title="lookahead plugins")
    for col in ("group", "name", "distribution", "version", "summary"):
        table.add_column(col)
    for r in rows:
        summary = r["summary"] if r["status"] == "ok" else f"[red]{r['status']}[/]"
        table.add_row(r["group"], r["name"], r["distribution"], r["version"], summary)
    out_console.print(table)


def _one(name: str, kind: str | None, session: Any) -> None:
    from ..errors import UserError

    kinds = [kind] if kind else list(GROUPS)
    matches = [e for k in kinds for e in registry.list_plugins(k) if e.name == name]
    if not matches:
        available = ", ".join(sorted({e.name for e in registry.list_plugins(kind)}))
        raise UserError(f"unknown plugin '{name}'; available: {available}")
    kinds_found = sorted({e.kind for e in matches})
    if len(kinds_found) > 1:
        raise UserError(
            f"'{name}' names a plugin of several kinds ({', '.join(kinds_found)}); "
            "add --kind"
        )
    entry = registry.find(kinds_found[0], name)
    factory = registry.load(entry.kind, entry.name)
    rows = option_rows(factory.Options)
    report = {
        "group": entry.group,
        "name": entry.name,
        "distribution": entry.distribution,
        "version": entry.version,
        "summary": factory.summary,
        "api_version": factory.api_version,
        "options": rows,
    }
    if session.json_out:
        session.finish(None, report)
        return
    table = Table(title=f"{entry.kind} plugin '{entry.name}' ({entry.distribution} "
                  f"{entry.version}): {factory.summary}")
    for col in ("option", "type", "default", "description"):
        table.add_column(col, overflow="fold")
    for r in rows:
        table.add_row(r["option"], r["type"], repr(r["default"]), r["description"])
    out_console.print(table)
