"""What every subcommand shares: its options, its config layers, error handling and
report output.

A command parses its flags, calls one stage (:mod:`lookahead_cli.stages`) and returns
its report, which :func:`command` prints::

    @command("collect", plugins=("inherited_sim",))
    def collect(session: Session, transitions: TransitionsOpt = None) -> StageReport:
        return stages.collect(session.layers(flags({"transitions": transitions})),
                              session.run_dir)

:func:`command` adds the options every command shares (``--config``, ``--set``,
``--run-dir``, ``--seed``, ``--device``, the plugin flags, ``--json``, ``--debug``).

``guard`` turns a :class:`~lookahead_cli.errors.UserError` into one line on stderr and
exit code 2 (a traceback with ``--debug``).
"""

from __future__ import annotations

import contextlib
import inspect
import json
import sys
import typing
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from pydantic import BaseModel, Field
from rich.markdown import Markdown
from rich.markup import escape

from .. import config as cfgmod
from .. import registry, runs
from ..console import err_console, out_console
from ..errors import PluginError, UserError
from ..registry import Shortcut
from ..stages.base import Layers, StageReport, finish_run, open_run
from .options import GRID_PATHS, Grid, field_option, grid_option, shortcut_option

# --------------------------------------------------------------------------- options


class _Plugins(cfgmod.CommandConfig):
    """The plugin choices of the commands, for the plugin flags' help."""

    sim: cfgmod.SimulatorChoice = Field(default_factory=cfgmod.SimulatorChoice,
                                        description="Simulator.")
    policy: cfgmod.PolicyChoice = Field(default_factory=cfgmod.PolicyChoice,
                                        description="Policy.")
    dynamics: cfgmod.DynamicsChoice = Field(default_factory=cfgmod.DynamicsChoice,
                                            description="Dynamics model.")
    planner: cfgmod.PlannerChoice = Field(default_factory=cfgmod.PlannerChoice,
                                          description="Planner.")


class _Inherited(cfgmod.CommandConfig):
    """A simulator laid over the policy run's (collect, plan-eval and the sweeps)."""

    sim: cfgmod.SimOverride = Field(default_factory=cfgmod.SimOverride,
                                    description="Simulator.")


ConfigOpt = Annotated[
    Optional[list[Path]],
    typer.Option(
        "--config",
        help="YAML config file; repeatable, deep-merged in order (later wins).",
        show_default=False,
    ),
]
SetOpt = Annotated[
    Optional[list[str]],
    typer.Option(
        "--set",
        help="Override one field, e.g. --set num_envs=8; repeatable, "
        "applied after --config files; typed and validated.",
        show_default=False,
    ),
]
RunDirOpt = Annotated[
    Optional[Path],
    typer.Option("--run-dir", help="Where this run writes (default: runs/<command>/<time>).",
                 show_default=False),
]
SeedOpt = field_option(cfgmod.CommandConfig, "seed", "--seed")
DeviceOpt = field_option(cfgmod.CommandConfig, "device", "--device")
JsonOpt = Annotated[
    bool,
    typer.Option("--json", help="Print the report as one JSON object on stdout; "
                 "progress and logs go to stderr."),
]
DebugOpt = Annotated[bool, typer.Option("--debug", help="Show tracebacks on errors.")]
SimOpt = field_option(_Plugins, "sim.name", "--sim")
#: ``--sim`` of the commands that take the policy run's simulator by default.
InheritedSimOpt = field_option(_Inherited, "sim.name", "--sim")
PolicyOpt = field_option(_Plugins, "policy.name", "--policy")
DynamicsOpt = field_option(_Plugins, "dynamics.name", "--dynamics")
PlannerOpt = field_option(_Plugins, "planner.name", "--planner")
PolicyRunOpt = Annotated[
    Optional[Path],
    typer.Option("--policy-run", help="Run directory of a train-policy run, or one of its "
                 "checkpoints (RUN/checkpoints/NAME, also while it trains).",
                 show_default=False),
]
DynamicsRunOpt = Annotated[
    Optional[Path],
    typer.Option("--dynamics-run", help="Run directory of a fit-dynamics run.",
                 show_default=False),
]
DatasetOpt = Annotated[
    Optional[Path],
    typer.Option("--dataset", help="Transition dataset (HDF5) from collect or train-policy.",
                 show_default=False),
]


# --------------------------------------------------------------------------- session


@dataclass
class Session:
    """The common options of one command invocation and what it does with them."""

    command: str
    config: list[Path] | None = None
    set_: list[str] | None = None
    run_dir: Path | None = None
    seed: int | None = None
    device: str | None = None
    json_out: bool = False
    debug: bool = False
    plugin_flags: dict[str, str | None] = field(default_factory=dict)
    section_flags: dict[str, Any] = field(default_factory=dict)
    shortcut_flags: dict[str, Any] = field(default_factory=dict)

    @contextlib.contextmanager
    def guard(self) -> Iterator[None]:
        """Map user errors to one stderr line and exit code 2 (a fault inside a plugin:
        exit code 1, its traceback in the run's error.log); Ctrl-C to exit 130. A run
        that ends by an exception is marked failed (:func:`runs.recording_failures`)."""
        opened: list[runs.RunDir] = []
        try:
            with runs.recording_failures() as opened:
                yield
        except UserError as exc:
            if self.debug:
                raise
            message = str(exc)
            logs = [str(r.file(runs.ERROR_LOG)) for r in opened if r.status == "failed"]
            if isinstance(exc, PluginError) and logs:
                message += f" (traceback in {logs[-1]}; --debug prints it)"
            err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False,
                              soft_wrap=True)
            raise typer.Exit(code=exc.exit_code) from None
        except KeyboardInterrupt:
            if self.debug:
                raise
            err_console.print("interrupted", highlight=False)
            raise typer.Exit(code=130) from None

    def layers(self, flags: dict[str, Any] | None = None) -> Layers:
        """The config's sources: ``--config``, ``--set``, then the flags (by config path)."""
        all_flags: dict[str, Any] = {"seed": self.seed, "device": self.device}
        for section, name in self.plugin_flags.items():
            all_flags[f"{section}.name"] = name
        all_flags.update(self.section_flags)
        all_flags.update(self.shortcut_flags)
        all_flags.update(flags or {})
        return Layers(list(self.config or []), list(self.set_ or []), all_flags)

    def resolve(
        self, model: type[cfgmod.CommandConfig], flags: dict[str, Any] | None = None,
        load_plugins: bool = True,
    ) -> cfgmod.Resolved:
        """Resolve the command's config from defaults, files, --set and flags."""
        return self.layers(flags).resolve(model, load_plugins=load_plugins)

    def open_run(self, resolved: cfgmod.Resolved, tag: str = "") -> runs.RunDir:
        """Create the run directory and write ``config.yaml`` and a first manifest."""
        return open_run(self.command, resolved, self.run_dir, tag)

    def finish(
        self, run: runs.RunDir | None, report: dict[str, Any], markdown: str = "",
        status: str = "finished",
    ) -> None:
        """Write the final manifest (with a run) and print the report."""
        self.show(finish_run(run, report, markdown, status))

    def show(self, report: StageReport) -> None:
        """Print a stage's report (JSON or Markdown); exit with its code if not 0."""
        if self.json_out:
            sys.stdout.write(json.dumps(report.data, default=_json_default) + "\n")
            sys.stdout.flush()
        elif report.markdown:
            out_console.print(Markdown(report.markdown))
        else:
            out_console.print_json(json.dumps(report.data, default=_json_default))
        if report.exit_code:
            raise typer.Exit(code=report.exit_code)


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


#: The options every stage command takes, in the order --help lists them.
COMMON: dict[str, tuple[Any, Any]] = {
    "config": (ConfigOpt, None),
    "set_": (SetOpt, None),
    "run_dir": (RunDirOpt, None),
    "seed": (SeedOpt, None),
    "device": (DeviceOpt, None),
}
#: ``--json`` and ``--debug``, last in every command.
OUTPUT: dict[str, tuple[Any, Any]] = {"json_out": (JsonOpt, False), "debug": (DebugOpt, False)}
#: The plugin flags a command may take (each sets ``<name>.name``).
PLUGIN_OPTIONS: dict[str, Any] = {"sim": SimOpt, "inherited_sim": InheritedSimOpt,
                                  "policy": PolicyOpt, "dynamics": DynamicsOpt,
                                  "planner": PlannerOpt}


def command(name: str, plugins: tuple[str, ...] = (), common: tuple[str, ...] = tuple(COMMON),
            replace: dict[str, Any] | None = None, sweep: bool = False,
            shortcuts: str | None = None, grid_model: type[BaseModel] | None = None,
            grids: Mapping[str, Grid] | None = None) -> Callable[[Callable[..., Any]], Any]:
    """Make ``fn(session, **flags) -> StageReport | None`` a typer command.

    The command gets the installed simulators' shortcut flags (with ``shortcuts``), then
    ``fn``'s own options, then the ``common`` ones (``--config``, ``--set``,
    ``--run-dir``, ``--seed``, ``--device``), the ``plugins`` flags (``inherited_sim`` is
    ``--sim`` of a command that takes the policy run's simulator), ``--json`` and
    ``--debug``. ``fn`` runs inside :meth:`Session.guard`; a report it returns is printed
    (:meth:`Session.show`); the shortcut flags reach it through :meth:`Session.layers`.

    Args:
        name: the command's name in manifests and default run directories.
        plugins: plugin flags it takes.
        common: common options it takes.
        replace: annotations that replace a common option's (e.g. reproduce's
            ``--run-dir``, the study directory).
        sweep: a sweep command: ``--executor``, ``--workers``, ``--address`` and
            ``--retries`` (the ``sweep`` section) come first.
        shortcuts: take the simulators' shortcut flags; where their defaults come from
            (:data:`~.options.FROM_SIMULATOR` or :data:`~.options.FROM_POLICY_RUN`).
        grid_model: the sweep config whose fields the ``grids`` set.
        grids: shortcuts taken as grids of values, by name.
    """
    from .sweep_flags import SWEEP_OPTIONS

    sections = dict(SWEEP_OPTIONS) if sweep else {}
    extra: dict[str, tuple[Any, Any]] = {k: (v, None) for k, v in sections.items()}
    extra.update({k: COMMON[k] for k in common})
    for key, annotation in (replace or {}).items():
        extra[key] = (annotation, extra[key][1])
    for plugin in plugins:
        extra["sim" if plugin == "inherited_sim" else plugin] = (PLUGIN_OPTIONS[plugin], None)
    extra.update(OUTPUT)

    def wrap(fn: Callable[..., Any]) -> StageCommand:
        return StageCommand(fn, name, extra, tuple(sections), shortcuts, grid_model,
                            dict(grids or {}))

    return wrap


class StageCommand:
    """A command as typer calls it (made by :func:`command`).

    typer reads :attr:`__signature__` each time it builds the command line (every
    ``lookahead`` run, every ``CliRunner.invoke``), so the shortcut flags are those of the
    simulators installed then (:func:`lookahead_cli.registry.shortcuts`): a simulator
    without shortcuts adds none, and a command never names a simulator option of its own.
    A shortcut named like one of the command's flags is left out (the command's wins).
    """

    def __init__(self, fn: Callable[..., Any], name: str, extra: dict[str, tuple[Any, Any]],
                 sections: tuple[str, ...], shortcuts: str | None,
                 grid_model: type[BaseModel] | None, grids: dict[str, Grid]) -> None:
        self.fn, self.name, self.extra, self.sections = fn, name, extra, sections
        self.default_note, self.grid_model, self.grids = shortcuts, grid_model, grids
        self.__doc__, self.__name__ = fn.__doc__, fn.__name__
        self.__qualname__, self.__module__ = fn.__qualname__, fn.__module__
        own = list(inspect.signature(fn, eval_str=True).parameters.values())[1:]
        hints = typing.get_type_hints(fn, include_extras=True)
        self.own = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY, annotation=hints[p.name])
                    for p in own]

    def shortcuts(self) -> list[Shortcut]:
        """The shortcut flags this command takes now."""
        if self.default_note is None:
            return []
        taken = {p.name for p in self.own} | set(self.extra)
        return [s for s in registry.shortcuts() if s.name not in taken]

    def _annotation(self, shortcut: Shortcut) -> Any:
        grid = self.grids.get(shortcut.name)
        if grid is not None and self.grid_model is not None:
            return grid_option(self.grid_model, shortcut, grid.note)
        return shortcut_option(shortcut, self.default_note or "")

    @property
    def __signature__(self) -> inspect.Signature:  # noqa: PLW3201 - read by typer
        kw = inspect.Parameter.KEYWORD_ONLY
        params = [inspect.Parameter(s.name, kw, default=None, annotation=self._annotation(s))
                  for s in self.shortcuts()]
        params += self.own
        params += [inspect.Parameter(key, kw, default=default, annotation=annotation)
                   for key, (annotation, default) in self.extra.items()]
        return inspect.Signature(params)

    @property
    def __annotations__(self) -> dict[str, Any]:  # type: ignore[override]
        return {p.name: p.annotation for p in self.__signature__.parameters.values()}

    def __call__(self, **kw: Any) -> None:
        given = {s.name: (s, kw.pop(s.name, None)) for s in self.shortcuts()}
        shared = {key: kw.pop(key) for key in self.extra}
        section_flags = {f"sweep.{key}": shared.pop(key) for key in self.sections}
        session = session_from(self.name, **shared)
        session.section_flags = section_flags
        with session.guard():
            for name, (shortcut, value) in given.items():
                if value is None:
                    continue
                if name in self.grids and self.grid_model is not None:
                    session.shortcut_flags[GRID_PATHS[name]] = \
                        self.grids[name].parse(value, shortcut.flag)
                else:
                    session.shortcut_flags[shortcut.path] = value
            report = self.fn(session, **kw)
            if report is not None:
                session.show(report)


def session_from(command: str, **kw: Any) -> Session:
    """A :class:`Session` from a command's keyword arguments (common ones only)."""
    plugin_flags = {
        key: kw.pop(key) for key in ("sim", "policy", "dynamics", "planner") if key in kw
    }
    return Session(command=command, plugin_flags=plugin_flags, **kw)
