"""The plan-eval stage: PPO against PPO-MPC on the same starts (the paper's table).

plan-eval is one cell of the evaluation the sweeps run (:mod:`lookahead_cli.sweeps`):
:class:`~lookahead_cli.sweeps.sources.Sources` lays the user's simulator options over
the policy run's and gives the planner the policy's discount, and
:func:`~lookahead_cli.sweeps.evaluate.evaluate_methods` evaluates, here in this process
with a progress bar. Without ``policy_run`` and ``dynamics_run`` it evaluates the
shipped artifacts ``examples/pretrained/<object>-<actuation>/{policy,dynamics}``
(``$LOOKAHEAD_PRETRAINED`` overrides the root; object cube and actuation full unless
given), with :data:`SHIPPED_DEFAULTS` under every layer the user gives.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from pydantic import Field
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from .. import registry, runs
from ..artifacts import locate_policy, shipped
from ..config import PlannerChoice, Resolved, SimOverride, load_choice
from ..console import err_console, progress_display
from ..evaluation import EpisodeResult, episodes_csv
from ..metrics import rows_csv, rows_markdown
from ..sweeps.evaluate import evaluate_methods
from ..sweeps.sources import EvaluationConfig, Sources
from .base import Layers, StageReport, finish_run, open_run

COMMAND = "plan-eval"


class PlanEvalConfig(EvaluationConfig):
    """Config of ``plan-eval``."""

    timing_steps: int = Field(50, ge=0, description="Control steps timed per method with "
                              "one environment for seconds per step (0: not measured, "
                              "runtime per success is then null).")
    torch_threads: int | None = Field(1, ge=1, description="torch CPU threads (None: "
                                      "torch's default). One by default: the simulator's "
                                      "worker processes use the other cores.")
    video: bool = Field(False, description="Write episode.gif: one PPO (left) and one "
                        "PPO-MPC (right) episode from the same start.")
    video_width: int = Field(320, ge=16, description="Width of each video half (pixels).")
    video_height: int = Field(240, ge=16, description="Height of the video (pixels).")
    video_stride: int = Field(2, ge=1, description="Keep every n-th frame (60 Hz control "
                              "/ 2 = a 30 fps GIF).")


#: Defaults of a run from the shipped artifacts, below --config, --set and the flags:
#: 8 episodes per method (instead of 20) at the paper's H=2, N=1024, E=2.
SHIPPED_DEFAULTS: dict[str, Any] = {"episodes": 8}
#: Object and actuation of the shipped artifacts used when none is given.
SHIPPED_OBJECT, SHIPPED_ACTUATION = "cube", "full"


def resolve(layers: Layers) -> PlanEvalConfig:
    """plan-eval's config from its sources (plugins not loaded yet).

    Raises:
        UserError: a file, path or value that fails.
    """
    return layers.resolve(PlanEvalConfig, load_plugins=False).config


def _artifacts(cfg: PlanEvalConfig) -> None:
    """The shipped artifacts (and :data:`SHIPPED_DEFAULTS` under every field the user
    set) when neither run is given; both runs checked.

    Raises:
        UserError: a missing run or missing shipped artifacts.
    """
    if cfg.policy_run is None and cfg.dynamics_run is None:
        obj = cfg.sim.options.get("object") or SHIPPED_OBJECT
        act = cfg.sim.options.get("actuation") or SHIPPED_ACTUATION
        cfg.policy_run, cfg.dynamics_run = shipped(obj, act, "policy"), shipped(obj, act,
                                                                                 "dynamics")
        for key, value in SHIPPED_DEFAULTS.items():
            if key not in cfg.model_fields_set:
                setattr(cfg, key, value)
        err_console.print(f"using the shipped artifacts in {cfg.policy_run.parent} "
                          f"({cfg.episodes} episodes per method); --policy-run and "
                          "--dynamics-run take your own", highlight=False, markup=False,
                          soft_wrap=True)
    locate_policy(cfg.policy_run)
    runs.require_run_dir(cfg.dynamics_run, "--dynamics-run", must_have="model")


def plan_eval(cfg: PlanEvalConfig, run_dir: Path | None = None) -> StageReport:
    """Run PPO and PPO-MPC on the same seeds, starts and goals; the paper's table.

    Writes report.md, report.json, results.csv, episodes.csv and plan_eval.png (and
    episode.gif with ``video``) into the run directory.

    Args:
        cfg: the config (filled in here: the shipped runs when none is given, the
            simulator and planner choices with every option).
        run_dir: where the run writes.

    Raises:
        UserError: a config, artifact or plugin that fails (one line).
        KeyboardInterrupt: Ctrl-C (the manifest says ``interrupted``).
    """
    _artifacts(cfg)
    dev = runs.resolve_device(cfg.device)
    runs.set_torch_threads(cfg.torch_threads)
    sources = Sources(cfg, dev)
    methods = ["ppo", "ppo-mpc"]
    cell = sources.cell_config(sources.objects[0], methods, {})
    prun, drun = sources.policy_runs[0], sources.dynamics_runs[0]
    cfg.sim = SimOverride.model_validate(cell["sim"])
    cfg.planner = PlannerChoice.model_validate(cell["planner"])
    resolved = Resolved(cfg, {"sim": load_choice(cfg.sim, "sim"),
                              "planner": load_choice(cfg.planner, "planner")})
    run = open_run(COMMAND, resolved, run_dir, tag=str(cfg.sim.options.get("object", "")))
    run.add_plugin("policy", registry.find("policy", prun.policy_choice.name))
    run.add_plugin("dynamics", registry.find("dynamics", drun.choice.name))
    run.add_input("policy-run", prun.weights)
    run.add_input("dynamics-run", drun.weights)
    run.write_manifest("running")
    described = resolved.factory("sim").describe(resolved.options("sim"))
    trained_object = prun.sim.options.get("object")
    if trained_object is not None and described.get("object") != trained_object:
        err_console.print(f"note: the policy was trained on {trained_object}; evaluating on "
                          f"{described.get('object')}", highlight=False)
    if cfg.video:
        cell["video"] = {"path": str(run.file("episode.gif")), "width": cfg.video_width,
                         "height": cfg.video_height, "stride": cfg.video_stride}
    try:
        with _Progress(err_console, cfg.episodes) as progress:
            result = evaluate_methods(cell, progress)
    except KeyboardInterrupt:
        run.write_manifest("interrupted")
        raise
    data, markdown = _report(cfg, resolved, result, described, run,
                             {"policy_run": str(prun.path), "dynamics_run": str(drun.path)})
    return finish_run(run, data, markdown)


def _report(cfg: PlanEvalConfig, resolved: Resolved, result: dict[str, Any],
            described: dict[str, Any], run: runs.RunDir,
            inputs: dict[str, str]) -> tuple[dict[str, Any], str]:
    from ..plots.evaluation import plot_evaluation

    rows, gain, max_steps = result["rows"], result["gain"], result["max_episode_steps"]
    episodes = {name: [EpisodeResult.from_dict(e) for e in stats]
                for name, stats in result["episodes"].items()}
    runs.atomic_write_text(run.file("episodes.csv"), episodes_csv(episodes))
    runs.atomic_write_text(run.file("results.csv"), rows_csv(rows))
    what = (f"{described.get('object')} ({described.get('actuation')})"
            if described.get("object") else f"simulator '{cfg.sim.name}'")
    title = f"{what}: PPO vs PPO-MPC"
    plot_evaluation(rows, run.file("plan_eval.png"), title=title)
    popts = resolved.options("planner").model_dump(mode="json")
    settings = {"planner": cfg.planner.name, **popts, "episodes": cfg.episodes,
                "num_envs": cfg.num_envs, "seed": cfg.seed, "max_episode_steps": max_steps,
                "ppo_deterministic": cfg.ppo_deterministic, "timing_steps": cfg.timing_steps,
                "gamma_used": result["gamma_used"],
                "torch_threads": torch.get_num_threads()}
    files = ["report.md", "results.csv", "episodes.csv", "plan_eval.png"]
    files += ["episode.gif"] if cfg.video else []
    report = {"rows": rows, "gain": gain, "settings": settings, **inputs, "files": files}
    return report, _markdown(rows, gain, settings, title)


def _markdown(rows: list[dict], gain: dict, settings: dict, title: str) -> str:
    diff = gain["average_reward_difference"]
    lo, hi = diff["ci95"]
    pct = gain["average_reward_gain_pct"]
    ci = f" (95% CI {lo:.3f} to {hi:.3f})" if lo is not None else ""
    if settings["planner"] == "lookahead":
        planner = (f"H={settings.get('horizon')}, N={settings.get('trajectories')}, "
                   f"E={settings.get('elites')}")
    else:  # another planner plugin: its name and options, as report.json has them
        keys = ("planner", "episodes", "num_envs", "seed", "max_episode_steps",
                "ppo_deterministic", "timing_steps", "gamma_used", "torch_threads")
        planner = f"planner {settings['planner']} (" + ", ".join(
            f"{k}={v}" for k, v in settings.items() if k not in keys) + ")"
    lines = [
        f"# plan-eval: {title}", "",
        f"{planner}, {settings['episodes']} episodes per method on the "
        f"same starts (seed {settings['seed']}), at most {settings['max_episode_steps']} "
        "steps.", "",
        rows_markdown(rows),
        f"PPO-MPC minus PPO average reward, paired by episode: {diff['mean']:.3f}{ci}"
        + (f"; gain {pct:+.1f}%." if pct is not None else "."),
        "",
        "Average reward: per-step reward averaged over an episode, mean ± half-width of "
        "the 95% Student-t interval over episodes. Timesteps / success: "
        f"{settings['max_episode_steps']} / consecutive successes (inf: none). "
        "Runtime / success: timesteps per success x measured seconds per control step "
        "with one environment.",
    ]
    return "\n".join(lines) + "\n"


class _Progress:
    """A progress bar on stderr: episodes per method, then the timing and video phases."""

    def __init__(self, console: Console, episodes: int) -> None:
        self.episodes = episodes
        self.bar = progress_display(TextColumn("{task.description}"), BarColumn(),
                                    MofNCompleteColumn(), TimeElapsedColumn(), console=console)

    def __enter__(self) -> _Progress:
        self.bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.stop()

    def episode_callback(self, name: str) -> Any:
        task = self.bar.add_task(f"{name} episodes", total=self.episodes)
        return lambda _stats: self.bar.advance(task)

    def phase(self, text: str) -> None:
        self.bar.console.print(text, highlight=False)
