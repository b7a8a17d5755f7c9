"""What every stage shares: where its config comes from, its run directory and its report.

A stage module's ``resolve`` builds its typed config from :class:`Layers` (the config's
sources, lowest first); the stage function takes that config, runs, and returns a
:class:`StageReport`; it prints progress on stderr and never prints the report. The
command that called it prints the report; a study
(:mod:`lookahead_cli.reproduce`) keeps it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import config as cfgmod
from .. import runs
from ..console import err_console

#: Exit code of a stage stopped by Ctrl-C (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130


@dataclass
class Layers:
    """The sources of a stage's config, later wins: the model's defaults, ``config``
    files (deep-merged in order), ``sets`` (``path.to.field=value``), then ``flags``
    (``{"dotted.path": value}``; ``None``: not given).

    Attributes:
        config: YAML files.
        sets: ``--set`` items.
        flags: the command's own flags by the config path each sets.
    """

    config: list[Path] = field(default_factory=list)
    sets: list[str] = field(default_factory=list)
    flags: dict[str, Any] = field(default_factory=dict)

    def under(self, base: Path) -> Layers:
        """These layers with ``base`` as the lowest config file."""
        return dataclasses.replace(self, config=[Path(base), *self.config])

    def with_flags(self, **flags: Any) -> Layers:
        """These layers with more flags (dotted paths as keys; ``None``: not given)."""
        return dataclasses.replace(self, flags={**self.flags, **flags})

    def resolve(self, model: type[cfgmod.CommandConfig],
                load_plugins: bool = True) -> cfgmod.Resolved:
        """The validated config (see :func:`lookahead_cli.config.resolve`).

        Raises:
            UserError: a file, path or value that fails.
        """
        return cfgmod.resolve(model, self.config, self.sets, self.flags,
                              load_plugins=load_plugins)


@dataclass
class StageReport:
    """What a stage returns.

    Attributes:
        data: the report (written to ``report.json`` with ``run_dir`` first).
        markdown: the same as Markdown (``report.md``; empty: none).
        status: the manifest's final status (``finished``, ``stopped``, ...).
        run: the run directory (``None``: the stage wrote none, e.g. a dry run).
        exit_code: what the command exits with (0, 1 for failed cells, 130 after Ctrl-C).
    """

    data: dict[str, Any]
    markdown: str = ""
    status: str = "finished"
    run: runs.RunDir | None = None
    exit_code: int = 0


def with_plugins(cfg: cfgmod.CommandConfig) -> cfgmod.Resolved:
    """A validated config with the plugin of each of its plugin choices loaded (their
    options validated and filled in), as ``Layers.resolve`` does with ``load_plugins``.

    Raises:
        UserError: an unknown plugin, or options that fail validation.
    """
    resolved = cfgmod.Resolved(cfg)
    for name in type(cfg).model_fields:
        choice = getattr(cfg, name)
        if isinstance(choice, cfgmod.PluginChoice):
            resolved.plugins[name] = cfgmod.load_choice(choice, prefix=name)
    return resolved


def open_run(command: str, resolved: cfgmod.Resolved, run_dir: Path | None,
             tag: str = "") -> runs.RunDir:
    """Create the run directory and write ``config.yaml`` and a first manifest.

    Args:
        command: the command's name (the manifest's and the default directory's).
        resolved: the validated config and the plugins it selects.
        run_dir: where to write (``None``: ``runs/<command>/<time>-<tag>``).
        tag: suffix of the default directory.
    """
    path = run_dir or runs.default_run_dir(command, tag)
    run = runs.RunDir(path, command)
    run.seed = resolved.config.seed
    for role, (entry, _factory, _opts) in resolved.plugins.items():
        run.add_plugin(role, entry)
    run.write_config(cfgmod.dump_yaml(resolved.config))
    run.write_manifest("running")
    err_console.print(f"run directory: {run.path}", highlight=False)
    return run


def finish_run(run: runs.RunDir | None, data: dict[str, Any], markdown: str = "",
               status: str = "finished", exit_code: int = 0) -> StageReport:
    """Write ``report.json``, ``report.md`` and the final manifest; the stage's report."""
    if run is not None:
        data = {"run_dir": str(run.path), **data}
        runs.atomic_write_json(run.file("report.json"), data)
        if markdown:
            runs.atomic_write_text(run.file("report.md"), markdown)
        run.write_manifest(status)
    return StageReport(data, markdown, status, run, exit_code)
