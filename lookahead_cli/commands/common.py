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
import functools
import inspect
import json
import sys
import typing
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from pydantic import Field
from rich.markdown import Markdown
from rich.markup import escape

from .. import config as cfgmod
from .. import runs
from ..console import err_console, out_console
from ..errors import PluginError, UserError
from ..stages.base import Layers, StageReport, finish_run, open_run
from .options import field_option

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
        help="Override one field, e.g. --set sim.options.density=2; repeatable, "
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
ObjectOpt = Annotated[
    Optional[str],
    typer.Option("--object", help="Object, for simulators that have one (pybullet, "
                 "mujoco: cube, egg or parallelepiped); sets sim.options.object (default: "
                 "the policy run's, else the simulator's).", show_default=False),
]
ActuationOpt = Annotated[
    Optional[str],
    typer.Option("--actuation", help="Actuation, for simulators that have one (pybullet, "
                 "mujoco: full or under); sets sim.options.actuation (default: the policy "
                 "run's, else the simulator's).", show_default=False),
]
DensityOpt = Annotated[
    Optional[float],
    typer.Option("--density", help="Object density multiplier, for simulators with "
                 "objects (sets sim.options.density).", show_default=False),
]
SizeOpt = Annotated[
    Optional[float],
    typer.Option("--size", help="Object size multiplier, for simulators with objects "
                 "(sets sim.options.size).", show_default=False),
]
PolicyRunOpt = Annotated[
    Optional[Path],
    typer.Option("--policy-run", help="Run directory of a train-policy run.", show_default=False),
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
            replace: dict[str, Any] | None = None,
            sweep: bool = False) -> Callable[[Callable[..., Any]], Any]:
    """Make ``fn(session, **flags) -> StageReport | None`` a typer command.

    The command gets ``fn``'s own options, then the ``common`` ones (``--config``,
    ``--set``, ``--run-dir``, ``--seed``, ``--device``), the ``plugins`` flags
    (``inherited_sim`` is ``--sim`` of a command that takes the policy run's simulator),
    ``--json`` and ``--debug``. ``fn`` runs inside :meth:`Session.guard`; a report it
    returns is printed (:meth:`Session.show`).

    Args:
        name: the command's name in manifests and default run directories.
        plugins: plugin flags it takes.
        common: common options it takes.
        replace: annotations that replace a common option's (e.g. reproduce's
            ``--run-dir``, the study directory).
        sweep: a sweep command: ``--executor``, ``--workers``, ``--address`` and
            ``--retries`` (the ``sweep`` section) come first.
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

    def wrap(fn: Callable[..., Any]) -> Any:
        own = list(inspect.signature(fn, eval_str=True).parameters.values())[1:]
        hints = typing.get_type_hints(fn, include_extras=True)
        params = [p.replace(annotation=hints[p.name]) for p in own]
        params += [inspect.Parameter(key, inspect.Parameter.KEYWORD_ONLY, default=default,
                                     annotation=annotation)
                   for key, (annotation, default) in extra.items()]

        @functools.wraps(fn)
        def run(**kw: Any) -> None:
            shared = {key: kw.pop(key) for key in extra}
            section_flags = {f"sweep.{key}": shared.pop(key) for key in sections}
            session = session_from(name, **shared)
            session.section_flags = section_flags
            with session.guard():
                report = fn(session, **kw)
                if report is not None:
                    session.show(report)

        run.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
        run.__annotations__ = {p.name: p.annotation for p in params}
        del run.__wrapped__  # typer reads the signature above, not fn's
        return run

    return wrap


def session_from(command: str, **kw: Any) -> Session:
    """A :class:`Session` from a command's keyword arguments (common ones only)."""
    plugin_flags = {
        key: kw.pop(key) for key in ("sim", "policy", "dynamics", "planner") if key in kw
    }
    return Session(command=command, plugin_flags=plugin_flags, **kw)
