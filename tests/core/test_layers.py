"""The layers of the core: what may import what, and options declared once."""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Any

import typer

from lookahead_cli.cli import app
from lookahead_cli.commands import options as opts

CORE = Path(__file__).resolve().parents[2] / "lookahead_cli"


def _imports(path: Path) -> set[str]:
    """Absolute names of the modules a file imports (relative ones resolved)."""
    package = ".".join(path.relative_to(CORE.parent).with_suffix("").parts[:-1])
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)
    return out


def test_nothing_below_the_commands_imports_them_or_typer():
    offenders = []
    for path in sorted(CORE.rglob("*.py")):
        rel = path.relative_to(CORE)
        if rel.parts[0] == "commands" or rel.name == "cli.py":
            continue
        for name in _imports(path):
            if name == "typer" or name.startswith("typer.") or \
                    name.startswith("lookahead_cli.commands"):
                offenders.append(f"{rel}: {name}")
    assert offenders == []


def test_the_import_check_sees_relative_imports(tmp_path):
    # the check above would pass vacuously if relative imports were not resolved
    path = CORE / "stages" / "base.py"
    names = _imports(path)
    assert "lookahead_cli.config" in names and "lookahead_cli.runs" in names


def _options() -> list[tuple[str, Any]]:
    """Every option of every command, as ``(command, click option)``."""
    root = typer.main.get_command(app)
    out = []

    def walk(cmd: Any, name: str) -> None:
        if hasattr(cmd, "commands"):  # a group (typer ships its own click)
            for sub_name, sub in cmd.commands.items():
                walk(sub, f"{name} {sub_name}".strip())
            return
        out.extend((name, p) for p in cmd.params if p.param_type_name == "option")

    walk(root, "")
    return out


def test_every_default_shown_in_help_is_its_fields_default():
    made = {}
    for model, path, flag, note in opts.DECLARED:
        made.setdefault(flag, set()).add(opts.help_of(opts.field_of(model, path), note))
    shown = 0
    for command, option in _options():
        text = option.help or ""
        # a value typed by hand after "default:" would drift from its field's
        assert not re.search(r"\(default: -?[0-9]", text), (command, option.opts[0], text)
        found = re.search(r"\[default: ([^\]]*)\]", text)
        if not found:
            continue
        shown += 1
        flag = option.opts[0]
        assert text in made.get(flag, set()), f"{command} {flag}: not made from its field"
    assert shown >= 30  # the commands do declare their options from fields


def test_each_declared_option_sets_the_field_it_documents():
    for model, path, flag, _note in opts.DECLARED:
        name = flag.lstrip("-").replace("-", "_")
        if path.startswith("sweep."):
            # the executor section of the sweep commands (sweep_flags)
            assert path == f"sweep.{name}", (model.__name__, flag, path)
        elif name in opts.FLAG_PATHS or name in opts.GRID_PATHS:
            # a shared flag: the path every command's flags() gives it
            assert path in (opts.FLAG_PATHS.get(name), opts.GRID_PATHS.get(name)), \
                (model.__name__, flag, path)
        else:
            # a command's own flag: the field of its name
            assert path == name, (model.__name__, flag, path)


def test_a_shared_flag_sets_one_path_in_every_command():
    # flags() is the only way commands turn flags into config paths
    assert opts.flags({"horizon": 5}) == {"planner.options.horizon": 5}
    # simulator options are no entries of the table: the simulators declare their flags
    assert not any(p.startswith("sim.options.") for p in opts.FLAG_PATHS.values())
    assert opts.flags({"object": ["cube", "egg"]}, grid=("object",)) == {"object": ["cube",
                                                                                   "egg"]}
    assert opts.flags({"episodes": 3}) == {"episodes": 3}
    # every field of the grid table is a field of a sweep config
    from lookahead_cli.sweeps.cost import CostConfig
    from lookahead_cli.sweeps.generalize import GeneralizeConfig

    for path in opts.GRID_PATHS.values():
        assert path in GeneralizeConfig.model_fields or path in CostConfig.model_fields


def test_help_shows_the_fields_default_and_description():
    from lookahead_cli.planning.plugin import LookaheadOptions
    from lookahead_cli.stages.plan_eval import PlanEvalConfig

    info = opts.field_of(PlanEvalConfig, "planner.options.horizon")
    assert info is LookaheadOptions.model_fields["horizon"]
    text = opts.help_of(info)
    assert text.startswith(info.description) and text.endswith("[default: 2]")
    assert opts.help_of(PlanEvalConfig.model_fields["video"]).endswith("[default: false]")
