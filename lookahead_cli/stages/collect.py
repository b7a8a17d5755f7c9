"""The collect stage: a transition dataset from an exploratory policy.

With ``policy_run`` the actions are samples of the trained policy's distribution (plus
optional Gaussian noise, clipped to ``[-1, 1]``), and the simulator and its options are
the training run's, with the user's laid over them
(:func:`lookahead_cli.config.lay_sim_over`). Without it the actions are uniform random
in ``[-1, 1]`` (recorded as ``policy: uniform-random``), which needs no trained policy.
With ``dynamics_run`` too, every action is the planner's (PPO-MPC guided by the policy,
in that run's model; recorded as ``policy: planner``): with an ``oracle`` run this is
the simulator-backed teacher whose datasets serve as demonstrations
(``policy.options.demos`` of the ``ppo`` plugin).

With ``workers`` > 1 each worker process steps its own ``num_envs`` copies into a shard
under ``<run>/shards/``; the shards are merged into the dataset at the end. After a
Ctrl-C or a crash, partial shards are kept (``*.partial-<k>.h5``) and
:func:`merge_shards` merges them.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Optional

from pydantic import Field
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

from .. import layouts, runs
from ..artifacts import load_policy_run
from ..config import (
    CommandConfig,
    PlannerChoice,
    Resolved,
    SimOverride,
    lay_sim_over,
    load_choice,
)
from ..console import err_console, progress_display
from ..data.collector import UNIFORM, ShardJob, check_policy, run_shard, worker_main
from ..data.merge import merge_datasets
from ..data.reader import TransitionDataset
from ..data.schema import sim_summary
from ..errors import PluginError, RemoteTraceback, UserError
from .base import EXIT_INTERRUPTED, Layers, StageReport, finish_run, open_run
from .fit import check_run_dir

COMMAND = "collect"

#: Seeds of worker k are ``seed + k * SEED_STRIDE`` (so per-copy seeds never overlap).
SEED_STRIDE = 1_000_003


class CollectConfig(CommandConfig):
    """Config of ``collect``."""

    sim: SimOverride = Field(default_factory=SimOverride, description="Simulator: the "
                             "policy run's, with these options laid over it (without a "
                             "policy run: pybullet).")
    policy_run: Optional[Path] = Field(None, description="train-policy run (or one of its "
                                       "checkpoints, RUN/checkpoints/NAME) whose policy "
                                       "explores; None: uniform random actions in [-1, 1].")
    transitions: int = Field(100_000, gt=0, description="Transitions to collect, over all "
                             "copies (rounded up to whole steps of every copy).")
    dynamics_run: Optional[Path] = Field(
        None, description="fit-dynamics run to plan in: with it every action is the "
        "planner's, guided by the --policy-run policy (an oracle run: the simulator-backed "
        "teacher); None: the policy's own actions.")
    planner: PlannerChoice = Field(default_factory=PlannerChoice, description="Planner "
                                   "that acts when dynamics_run is given.")
    noise: float = Field(0.0, ge=0.0, description="Standard deviation of Gaussian noise added "
                         "to every action before clipping to [-1, 1].")
    deterministic: bool = Field(False, description="Take the policy's mean action instead of "
                                "sampling its distribution.")
    num_envs: int = Field(16, gt=0, description="Environment copies stepped together, per "
                          "worker.")
    workers: int = Field(1, ge=1, le=64, description="Worker processes, each with its own "
                         "environment and shard; shards are merged at the end.")
    out: Optional[Path] = Field(None, description="The dataset file (default: "
                                "<run>/transitions.h5).")
    torch_threads: int | None = Field(1, ge=1, description="torch CPU threads of this "
                                      "process (None: torch's default), where the policy "
                                      "runs when workers is 1; each worker process uses one.")


def resolve(layers: Layers) -> CollectConfig:
    """collect's config from its sources (the simulator not laid over the policy run's
    yet, plugins not loaded).

    Raises:
        UserError: a file, path or value that fails.
    """
    return layers.resolve(CollectConfig, load_plugins=False).config


def collect(cfg: CollectConfig, run_dir: Path | None = None,
            force: bool = False) -> StageReport:
    """Collect a transition dataset (HDF5) with an exploratory policy.

    Args:
        cfg: the config (its simulator is laid over the policy run's here).
        run_dir: where the run writes.
        force: overwrite ``out``, write into a non-empty ``run_dir``.

    Returns:
        the report; ``exit_code`` 130 when Ctrl-C stopped the workers (partial shards
        are kept and listed).

    Raises:
        UserError: a config, policy or output that fails.
    """
    check_run_dir(run_dir, force)
    runs.set_torch_threads(cfg.torch_threads)
    pr = None
    if cfg.dynamics_run is not None and cfg.policy_run is None:
        raise UserError("collect with --dynamics-run plans with a policy: give --policy-run")
    if cfg.policy_run is not None:
        pr = load_policy_run(cfg.policy_run, runs.resolve_device(cfg.device))
    cfg.sim = lay_sim_over(pr.sim if pr is not None else None, cfg.sim)
    resolved = Resolved(cfg, {"sim": load_choice(cfg.sim, "sim")})
    return _collect(resolved, pr, run_dir, force)


def _planner(cfg: CollectConfig, pr: Any, simulator: str, task: Any) -> dict[str, Any]:
    """Check the planner and model run before collecting; their dataset attributes.

    Builds the planner once here so that a model of another layout or bad planner
    options fail in one line before any worker starts.
    """
    from ..artifacts import load_dynamics_run
    from ..planning.build import build_planner

    device = runs.resolve_device(cfg.device)
    drun = load_dynamics_run(Path(str(cfg.dynamics_run)), device)
    build_planner(cfg.planner, task, simulator, pr.policy, drun, device, cfg.seed)
    return {"planner": cfg.planner.name, "planner_options": cfg.planner.options,
            "dynamics_run": str(Path(str(cfg.dynamics_run)).resolve()),
            "dynamics_plugin": drun.choice.name, "dynamics_weights": str(drun.weights)}


def _check_out(path: Path | None, force: bool) -> None:
    if path is not None and Path(path).exists() and not force:
        raise UserError(f"--out {path} exists; pass --force to overwrite it")


def _collect(resolved: Resolved, pr: Any, run_dir: Path | None, force: bool) -> StageReport:
    cfg: CollectConfig = resolved.config
    _check_out(cfg.out, force)
    entry, factory, options = resolved.plugins["sim"]
    if pr is not None:
        task = factory.make_task(options)
        if pr.layout is not None:
            layouts.require_match(layouts.FullLayout.of_task(task, entry.name), pr.layout,
                                  f"simulator '{entry.name}'", f"policy run {pr.path}")
        check_policy(pr.policy, task)
    planner = _planner(cfg, pr, entry.name, factory.make_task(options)) \
        if cfg.dynamics_run is not None else None
    run = open_run(COMMAND, resolved, run_dir,
                   tag=str(factory.describe(options).get("object") or cfg.sim.name))
    out = Path(cfg.out) if cfg.out is not None else run.file("transitions.h5")
    digest = run.add_input("policy", pr.weights) if pr is not None else ""
    device = runs.resolve_device(cfg.device)
    sampling = UNIFORM if pr is None else ("mean" if cfg.deterministic else "sample")
    attrs = {
        "simulator": entry.name, "simulator_version": entry.version,
        "sim_options": options.model_dump(mode="json"),
        "policy": UNIFORM if pr is None else ("policy-run" if planner is None else "planner"),
        "policy_run": str(pr.path) if pr is not None else "",
        "policy_plugin": pr.policy_choice.name if pr is not None else "",
        "policy_sha256": digest,
        "sampling": sampling if planner is None else "planner",
        "noise": cfg.noise, "collect_seed": cfg.seed,
    }
    if planner is not None:
        attrs.update(planner)
        attrs["dynamics_sha256"] = run.add_input("dynamics", Path(planner["dynamics_weights"]))
    shares = [cfg.transitions // cfg.workers + (k < cfg.transitions % cfg.workers)
              for k in range(cfg.workers)]
    jobs = [ShardJob(
        index=k, sim_target=entry.target, sim_name=entry.name,
        sim_options=options.model_dump(mode="json"), num_envs=cfg.num_envs,
        seed=cfg.seed + k * SEED_STRIDE, transitions=shares[k],
        path=str(out if cfg.workers == 1 else run.file("shards") / f"shard-{k:03d}.h5"),
        policy_run=str(pr.path) if pr is not None else None, device=str(device),
        noise=cfg.noise, deterministic=cfg.deterministic, attrs=attrs,
        overwrite=force or cfg.workers > 1, sim_label=entry.label,
        dynamics_run=str(cfg.dynamics_run) if planner is not None else None,
        planner=cfg.planner.model_dump(mode="json") if planner is not None else None)
        for k in range(cfg.workers) if shares[k] > 0]
    total = sum(math.ceil(j.transitions / j.num_envs) * j.num_envs for j in jobs)
    policy_text = f"policy {pr.path}" if pr is not None else "uniform random actions"
    if planner is not None:
        policy_text = f"planner {cfg.planner.name} guided by {policy_text} in {cfg.dynamics_run}"
    err_console.print(f"collecting {total} transitions from {cfg.sim.name} "
                      f"({len(jobs)} worker(s) x {cfg.num_envs} copies) with {policy_text}",
                      highlight=False)
    started = time.perf_counter()
    with runs.StopFlag() as stop, _progress(total) as bar:
        advance = bar.advance

        if len(jobs) == 1:
            summaries = [run_shard(jobs[0], factory=factory,
                                   policy=pr.policy if pr is not None else None,
                                   progress=advance, should_stop=stop)]
        else:
            summaries = _run_workers(jobs, advance, stop)
    interrupted = any(s["interrupted"] for s in summaries)
    if not interrupted and len(jobs) > 1:
        merge_datasets([Path(s["path"]) for s in summaries], out, overwrite=force)
        for s in summaries:
            Path(s["path"]).unlink(missing_ok=True)
        run.file("shards").rmdir()
    seconds = time.perf_counter() - started
    report = _report(summaries, out, attrs, cfg, seconds, interrupted)
    if not interrupted:
        run.note(dataset=str(out), dataset_sha256=runs.sha256_of(out))
    return finish_run(run, report, _markdown(report),
                      status="interrupted" if interrupted else "finished",
                      exit_code=EXIT_INTERRUPTED if interrupted else 0)


class _progress:
    """A rich progress bar over transitions on stderr, with the episodes finished so far
    and their mean goals reached (a teacher's quality shows while it collects)."""

    def __init__(self, total: int) -> None:
        self.progress = progress_display(TextColumn("[bold]collect[/]"), BarColumn(),
                                         MofNCompleteColumn(), TextColumn("transitions"),
                                         TextColumn("| {task.fields[episodes]} episodes "
                                                    "done, {task.fields[goals_per_episode]} "
                                                    "goals per episode"),
                                         TimeRemainingColumn())
        self.task = self.progress.add_task("collect transitions", total=total, episodes=0,
                                           goals_per_episode="-")
        self.episodes, self.successes = 0, 0.0

    def advance(self, n: int, successes: list[float]) -> None:
        """``n`` transitions more; ``successes`` of the episodes that just finished."""
        clean = [v for v in successes if math.isfinite(v)]
        self.episodes += len(clean)
        self.successes += sum(clean)
        mean = f"{self.successes / self.episodes:.2f}" if self.episodes else "-"
        self.progress.update(self.task, advance=n, episodes=self.episodes,
                             goals_per_episode=mean)

    def __enter__(self) -> _progress:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()


def _run_workers(jobs: list[ShardJob], advance: Any,
                 should_stop: Any) -> list[dict[str, Any]]:
    """Run every job in its own spawned process; returns their summaries in order.

    When ``should_stop()`` turns true (this process got Ctrl-C or SIGTERM: a signal sent
    to it alone, not to its process group, reaches no worker) the workers are told
    through a shared event, and each keeps its partial shard."""
    import multiprocessing as mp
    import queue as queue_mod

    ctx = mp.get_context("spawn")
    messages = ctx.Queue()
    stop_event = ctx.Event()
    procs = {j.index: ctx.Process(target=worker_main, args=(j, messages, stop_event),
                                  daemon=False)
             for j in jobs}
    for p in procs.values():
        p.start()
    summaries: dict[int, dict[str, Any]] = {}
    error: str | None = None
    fault: str | None = None
    try:
        while len(summaries) < len(procs):
            if should_stop() and not stop_event.is_set():
                stop_event.set()
            try:
                kind, index, payload = messages.get(timeout=0.5)
            except queue_mod.Empty:
                dead = [k for k, p in procs.items() if not p.is_alive() and k not in summaries]
                if dead and messages.empty():
                    error = error or (f"worker {dead[0]} died (exit code "
                                      f"{procs[dead[0]].exitcode})")
                    break
                continue
            if kind == "progress":
                advance(*payload)
            elif kind == "done":
                summaries[index] = payload
            else:
                text = payload[0] if kind == "fault" else payload
                if kind == "fault" and error is None:
                    fault = payload[1]
                error = error or f"worker {index}: {text}"
                summaries[index] = {"interrupted": True, "path": None, "error": text}
                for k, p in procs.items():  # the others keep partial shards
                    if k not in summaries and p.is_alive():
                        p.terminate()
    finally:
        for p in procs.values():
            p.join(timeout=30)
    if fault is not None:  # a plugin fault in a worker: exit code 1, its traceback chained
        raise PluginError(f"collect: {error}") from RemoteTraceback(fault)
    if error is not None:
        raise UserError(f"collect: {error}")
    return [summaries[j.index] for j in jobs]


def _report(summaries: list[dict[str, Any]], out: Path, attrs: dict[str, Any],
            cfg: CollectConfig, seconds: float, interrupted: bool) -> dict[str, Any]:
    n = sum(int(s["transitions"]) for s in summaries)

    def mean(key: str) -> float | None:
        pairs = [(s[key], s["finished_episodes"]) for s in summaries
                 if s.get(key) is not None and s["finished_episodes"]]
        total = sum(w for _, w in pairs)
        return sum(v * w for v, w in pairs) / total if total else None

    report: dict[str, Any] = {
        "dataset": None if interrupted else str(out),
        "transitions": n,
        "episodes": sum(int(s["episodes"]) for s in summaries),
        "finished_episodes": sum(int(s["finished_episodes"]) for s in summaries),
        "mean_episode_return": mean("mean_episode_return"),
        "mean_episode_length": mean("mean_episode_length"),
        "mean_episode_successes": mean("mean_episode_successes"),
        "workers": len(summaries), "num_envs": cfg.num_envs,
        "simulator": attrs["simulator"], "sim_options": attrs["sim_options"],
        "policy": attrs["policy"], "policy_run": attrs["policy_run"], "noise": cfg.noise,
        "seconds": seconds, "transitions_per_s": n / seconds if seconds > 0 else None,
        "interrupted": interrupted,
    }
    if interrupted:
        report["partial_shards"] = [s["path"] for s in summaries if s.get("path")]
    else:
        report["size_bytes"] = out.stat().st_size
    return report


def _markdown(r: dict[str, Any]) -> str:
    def f(v: Any) -> str:
        return "–" if v is None else f"{v:.2f}"

    lines = [f"# collect: {r['transitions']} transitions", ""]
    if r["interrupted"]:
        shards = " ".join(f"--merge {p}" for p in r["partial_shards"])
        lines += ["Interrupted: the partial shards are kept; merge them with", "",
                  f"    lookahead collect {shards} --out FILE", ""]
    else:
        lines += [f"Dataset: `{r['dataset']}` ({r['size_bytes'] / 2**20:.1f} MiB)", ""]
    lines += [
        f"Simulator {sim_summary(r['simulator'], r['sim_options'])}; policy: {r['policy']} "
        f"{r['policy_run']}; action noise {r['noise']}.",
        "",
        "| episodes (finished) | mean return | mean length | mean successes | workers x envs "
        "| transitions/s |",
        "|---|---|---|---|---|---|",
        f"| {r['episodes']} ({r['finished_episodes']}) | {f(r['mean_episode_return'])} | "
        f"{f(r['mean_episode_length'])} | {f(r['mean_episode_successes'])} | "
        f"{r['workers']} x {r['num_envs']} | {f(r['transitions_per_s'])} |",
        "",
    ]
    return "\n".join(lines)


def merge_shards(cfg: CollectConfig, shards: list[Path], run_dir: Path | None = None,
                 force: bool = False) -> StageReport:
    """Merge dataset shards (e.g. the partial ones of a stopped collect) into ``out``.

    Raises:
        UserError: no ``out``, an ``out`` that exists without ``force``, or a bad shard.
    """
    cfg.sim = lay_sim_over(None, cfg.sim)
    resolved = Resolved(cfg)
    check_run_dir(run_dir, force)
    if cfg.out is None:
        raise UserError("--merge needs --out FILE")
    _check_out(cfg.out, force)
    run = open_run(COMMAND, resolved, run_dir, tag="merge")
    for shard in shards:
        run.add_input("shard", shard)
    out = merge_datasets(shards, Path(cfg.out), overwrite=force)
    with TransitionDataset(out) as ds:
        report = {"dataset": str(out), "transitions": ds.num_transitions,
                  "episodes": ds.num_episodes, "merged": [str(s) for s in shards]}
    run.note(dataset=str(out), dataset_sha256=runs.sha256_of(out))
    return finish_run(run, report, f"# collect --merge\n\nMerged {len(shards)} shards into "
                      f"`{out}`: {report['transitions']} transitions, {report['episodes']} "
                      "episodes.\n")
