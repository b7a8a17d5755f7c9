"""The fit-dynamics stage: a dynamics model fitted on a transition dataset, and its errors.

The run directory (see :mod:`lookahead_cli.artifacts`) gets ``model/`` (the best
weights, loadable by the plugin's ``load``), ``dataset.json`` (the dataset's attributes,
path, sha256 and split), ``checkpoints/{best,last}``, ``metrics.jsonl`` (one row per
epoch), ``tensorboard/``, ``trajectory.png`` and ``report.json``/``report.md``: the
paper's error table (RMSE train/test, MAE per component on the test set) and open-loop
errors after 1, 2, 5 and 20 steps on held-out episodes.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Optional

from pydantic import Field
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn

from .. import layouts, registry, runs
from ..config import CommandConfig, DynamicsChoice, Options, Resolved
from ..console import err_console, progress_display
from ..contracts import EpochBudget, TrainContext
from ..data import model_errors, report
from ..data.reader import TransitionDataset, open_dataset
from ..errors import UserError
from ..plots.dynamics import plot_trajectory
from .base import Layers, StageReport, finish_run, open_run, with_plugins

COMMAND = "fit-dynamics"


class SplitOptions(Options):
    """How the dataset is split, by episode."""

    val: float = Field(0.1, ge=0.0, lt=1.0, description="Fraction of transitions (whole "
                       "episodes) for validation (early stopping; 0: stop on the training "
                       "loss).")
    test: float = Field(0.1, gt=0.0, lt=1.0, description="Fraction of transitions (whole "
                        "episodes) held out for the report.")
    seed: int = Field(0, description="Seed of the episode shuffle.")


class FitDynamicsConfig(CommandConfig):
    """Config of ``fit-dynamics``."""

    dataset: Optional[Path] = Field(None, description="Transition dataset (HDF5).")
    dynamics: DynamicsChoice = Field(default_factory=DynamicsChoice,
                                     description="Dynamics-model plugin and its options.")
    split: SplitOptions = Field(default_factory=SplitOptions, description="Episode split.")
    max_memory_gb: float = Field(2.0, gt=0.0, description="Splits up to this size are held "
                                 "in memory; larger ones are streamed from disk.")
    open_loop_steps: list[int] = Field([1, 2, 5, 20], description="Horizons of the open-loop "
                                       "errors after k steps.")
    open_loop_windows: int = Field(4096, gt=0, description="Start points per horizon.")
    eval_max_transitions: int = Field(1_000_000, gt=0, description="Transitions of each "
                                      "split the one-step errors are computed on (at most).")
    plot_steps: int = Field(200, gt=0, description="Steps of the held-out episode plotted.")
    plot_restart_every: int = Field(20, gt=0, description="The plotted open-loop rollout "
                                    "restarts from the true state every this many steps.")
    check_simulator: bool = Field(True, description="When the dataset's simulator is "
                                  "installed, refuse a dataset whose layout differs from "
                                  "the layout that simulator gives for the recorded options.")
    tensorboard: bool = Field(True, description="Write TensorBoard events to tensorboard/.")
    torch_threads: Optional[int] = Field(None, gt=0, description="torch intra-op threads "
                                         "(None: torch's default).")


class EpochMonitor:
    """Progress bar over epochs, ``metrics.jsonl`` rows and TensorBoard scalars."""

    def __init__(self, run: runs.RunDir, total: int, tensorboard: bool) -> None:
        """``total``: epochs the bar counts to (0: unknown)."""
        self.run = run
        self.progress = progress_display(TextColumn("[bold]fit[/]"), BarColumn(),
                                         MofNCompleteColumn(),
                                         TextColumn("epochs  val {task.fields[val]}  "
                                                    "best {task.fields[best]}"))
        self.task = self.progress.add_task("fit", total=total or None, val="-", best="-")
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(log_dir=str(run.file("tensorboard")))

    def log(self, step: int, metrics: dict[str, Any]) -> None:
        clean = {k: float(v) for k, v in metrics.items()
                 if isinstance(v, (int, float)) and math.isfinite(float(v))}
        self.run.log_metrics({"step": int(step), **clean})
        if self.tb is not None:
            for key, value in clean.items():
                self.tb.add_scalar(f"fit/{key}", value, int(step))
        self.progress.update(self.task, completed=int(clean.get("epoch", 0)),
                             val=f"{clean.get('val_loss', float('nan')):.5f}",
                             best=f"{clean.get('best_val_loss', float('nan')):.5f}")

    def __enter__(self) -> EpochMonitor:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()
        if self.tb is not None:
            self.tb.close()


def check_run_dir(path: Path | None, force: bool) -> None:
    """Refuse to write into a non-empty run directory without ``--force``."""
    if path is not None and Path(path).is_dir() and any(Path(path).iterdir()) and not force:
        raise UserError(f"--run-dir {path} is not empty; pass --force to write into it")


def check_simulator(ds: TransitionDataset) -> str:
    """Compare the dataset's layout with its simulator's, when that simulator is installed.

    Returns:
        what was checked, for the report.
    """
    name = ds.attrs.get("simulator")
    if not isinstance(name, str) or not any(e.name == name
                                            for e in registry.list_plugins("simulator")):
        return f"not checked (simulator {name!r} not installed)"
    factory = registry.load("simulator", name)
    try:
        options = factory.Options.model_validate(ds.attrs.get("sim_options") or {})
    except Exception as exc:  # noqa: BLE001 - options of another version of the plugin
        raise UserError(f"{ds.path}: its simulator options no longer validate for "
                        f"'{name}': {str(exc).splitlines()[0]}") from exc
    task = factory.make_task(options)
    layouts.require_match(layouts.FullLayout.of_task(task, name),
                          layouts.FullLayout.from_attrs(ds.attrs),
                          f"simulator '{name}' with the dataset's options", f"dataset {ds.path}")
    return f"matches simulator '{name}'"


def resolve(layers: Layers) -> FitDynamicsConfig:
    """fit-dynamics's config from its sources (plugins not loaded yet).

    Raises:
        UserError: a file, path or value that fails.
    """
    return layers.resolve(FitDynamicsConfig, load_plugins=False).config


def fit_dynamics(cfg: FitDynamicsConfig, run_dir: Path | None = None,
                 force: bool = False) -> StageReport:
    """Fit a dynamics model on a transition dataset; report its errors.

    Early stopping on the validation loss; the report is the paper's table (RMSE on the
    train and test sets, MAE per component on the test set) plus open-loop errors on
    held-out episodes, and a plot of predicted against true trajectories.

    Args:
        cfg: the config (its dynamics plugin is loaded here).
        run_dir: where the run writes.
        force: write into a non-empty ``run_dir``.

    Raises:
        UserError: a plugin, dataset or directory that fails.
    """
    resolved = with_plugins(cfg)
    check_run_dir(run_dir, force)
    ds = open_dataset(cfg.dataset, max_memory_bytes=int(cfg.max_memory_gb * 2**30))
    with ds:
        return _run(resolved, cfg, ds, run_dir)


def _run(resolved: Resolved, cfg: FitDynamicsConfig, ds: TransitionDataset,
         run_dir: Path | None) -> StageReport:
    import torch

    sim_check = check_simulator(ds) if cfg.check_simulator else "not checked"
    splits = ds.split(val=cfg.split.val, test=cfg.split.test, seed=cfg.split.seed)
    device = runs.resolve_device(cfg.device)
    runs.set_torch_threads(cfg.torch_threads)
    runs.seed_everything(cfg.seed)
    factory, options = resolved.factory("dynamics"), resolved.options("dynamics")
    model = factory.create(ds.layout, ds.action_size, options, device)
    run = open_run(COMMAND, resolved, run_dir,
                   tag=f"{cfg.dynamics.name}-{ds.attrs.get('object', 'data')}")
    digest = run.add_input("dataset", ds.path)
    runs.atomic_write_json(run.file("dataset.json"), {
        **ds.attrs, "path": str(ds.path), "sha256": digest,
        "split": {**cfg.split.model_dump(), **splits.describe()}})
    layouts.write_run_layout(run.path, layouts.FullLayout.from_attrs(ds.attrs))
    err_console.print(f"dataset: {ds.num_transitions} transitions, {ds.num_episodes} "
                      f"episodes; layout {ds.layout.describe()}; {sim_check}", highlight=False)
    epochs = int(options.max_epochs) if isinstance(options, EpochBudget) else 0
    with runs.StopFlag() as stop:
        with EpochMonitor(run, epochs, cfg.tensorboard) as monitor:
            ctx = TrainContext(run_dir=run.path, total_steps=epochs,
                               device=device, seed=cfg.seed, resume_from=None,
                               log=monitor.log, should_stop=stop)
            summary = factory.fit(model, splits, options, ctx)
    model.save(run.file("model"))
    err_console.print("evaluating ...", highlight=False)
    started = time.perf_counter()
    limit = cfg.eval_max_transitions
    train = model_errors.one_step_errors(model, splits.train, max_transitions=limit)
    test = model_errors.one_step_errors(model, splits.test, max_transitions=limit)
    open_loop = model_errors.open_loop_errors(model, splits.test, tuple(cfg.open_loop_steps),
                                              max_windows=cfg.open_loop_windows, seed=cfg.seed)
    no_change = model_errors.NoChange(ds.layout, ds.action_size)
    baseline = {"train": model_errors.one_step_errors(no_change, splits.train,
                                                      max_transitions=limit),
                "test": model_errors.one_step_errors(no_change, splits.test,
                                                     max_transitions=limit)}
    episode = int(splits.test.episodes[int(torch.argmax(torch.as_tensor(
        ds.lengths[splits.test.episodes])))])
    traj = model_errors.trajectory(model, ds, episode, cfg.plot_steps, cfg.plot_restart_every)
    dt = ds.attrs.get("control_dt")
    plot_trajectory(traj, ds.layout, run.file("trajectory.png"),
                    dt=float(dt) if isinstance(dt, (int, float)) else None,
                    restart_every=cfg.plot_restart_every,
                    title=f"{cfg.dynamics.name} on {ds.path.name}: held-out episode {episode}")
    paper = report.paper_row(ds.attrs)
    out = {
        "dynamics": cfg.dynamics.name,
        "options": options.model_dump(mode="json"),
        "dataset": {"path": str(ds.path), "sha256": digest,
                    "num_transitions": ds.num_transitions, "num_episodes": ds.num_episodes,
                    "layout": ds.layout.describe(), "simulator_check": sim_check,
                    **{k: ds.attrs.get(k) for k in ("simulator", "object", "actuation",
                                                    "density", "size", "policy", "seed")}},
        "split": {**cfg.split.model_dump(), **splits.describe()},
        "fit": summary,
        "train": train,
        "test": test,
        "open_loop": open_loop,
        "baseline_no_change": baseline,
        "units": report.units(),
        "rmse_definition": "over every state value except prev_action, in state units",
        "plot": "trajectory.png",
        "plot_episode": episode,
        "model_dir": str(run.file("model")),
        "eval_seconds": time.perf_counter() - started,
    }
    if paper:
        out["paper"] = {"label": f"{ds.attrs.get('actuation')} {ds.attrs.get('object')}",
                        **paper}
    status = "interrupted" if stop.stopped else "finished"
    return finish_run(run, out, report.markdown(out), status=status)
