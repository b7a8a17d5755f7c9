"""``lookahead plan-eval``: PPO against PPO-MPC on the same starts (the paper's table).

Without ``--policy-run`` and ``--dynamics-run`` it evaluates the shipped artifacts
``examples/pretrained/<object>-<actuation>/{policy,dynamics}`` (``$LOOKAHEAD_PRETRAINED``
overrides the root; object cube and actuation full unless given), with
:data:`SHIPPED_DEFAULTS` under every layer the user gives, so that
``lookahead plan-eval --object cube`` finishes in a few minutes on 2 cores.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Optional

import numpy as np
import torch
import typer
from pydantic import Field
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from .. import checks, registry, runs
from ..artifacts import load_dynamics_run, load_policy_run, shipped
from ..config import (
    CommandConfig,
    PlannerChoice,
    Resolved,
    SimulatorChoice,
    deep_merge,
    load_choice,
)
from ..evaluation import (
    PlannerController,
    PolicyController,
    episodes_csv,
    evaluate,
    paired_gain,
    record_episode,
    seconds_per_step,
    side_by_side,
    summarize,
)
from ..metrics import rows_csv, rows_markdown
from ..planning.plugin import check_compatible
from .common import (
    ConfigOpt,
    DebugOpt,
    DeviceOpt,
    DynamicsRunOpt,
    JsonOpt,
    PlannerOpt,
    PolicyRunOpt,
    RunDirOpt,
    SeedOpt,
    SetOpt,
    err_console,
    session_from,
)


class SimOverride(SimulatorChoice):
    """Simulator settings laid over the policy run's (what is given here wins)."""

    name: str | None = Field(None, description="Simulator plugin (default: the policy "
                             "run's simulator).")


class PlanEvalConfig(CommandConfig):
    """Config of ``plan-eval``."""

    sim: SimOverride = Field(default_factory=SimOverride, description="Simulator: the "
                             "policy run's, with these options laid over it (e.g. object).")
    planner: PlannerChoice = Field(default_factory=PlannerChoice, description="Planner.")
    episodes: int = Field(20, ge=1, description="Episodes per method (the same starts "
                          "for both).")
    num_envs: int = Field(4, ge=1, description="Environment copies stepped together.")
    ppo_deterministic: bool = Field(True, description="PPO acts with the policy's mean "
                                    "action (true) or samples it (false); the planner "
                                    "always samples its imagined actions.")
    timing_steps: int = Field(50, ge=0, description="Control steps timed per method with "
                              "one environment for seconds per step (0: not measured, "
                              "runtime per success is then null).")
    threads: int | None = Field(1, ge=1, description="torch CPU threads (None: torch's "
                                "default). One by default: the simulator's worker "
                                "processes use the other cores, and oversubscribed torch "
                                "threads made planning ~20x slower on a busy 2-core machine.")
    video: bool = Field(False, description="Write episode.gif: one PPO (left) and one "
                        "PPO-MPC (right) episode from the same start.")
    video_width: int = Field(320, ge=16, description="Width of each video half (pixels).")
    video_height: int = Field(240, ge=16, description="Height of the video (pixels).")
    video_stride: int = Field(2, ge=1, description="Keep every n-th frame (60 Hz control "
                              "/ 2 = a 30 fps GIF).")


#: Defaults of a run from the shipped artifacts, below --config, --set and the flags:
#: 8 episodes per method (instead of 20) at the paper's H=2, N=1024, E=2, about 3 minutes
#: for PPO-MPC on 4 copies of 600-step episodes on a shared 2-core machine.
SHIPPED_DEFAULTS: dict[str, Any] = {"episodes": 8}
#: Object and actuation of the shipped artifacts used when none is given.
SHIPPED_OBJECT, SHIPPED_ACTUATION = "cube", "full"


ObjectOpt = Annotated[Optional[str], typer.Option(
    "--object", help="Object (sets sim.options.object) (default: the policy run's).",
    show_default=False)]
ActuationOpt = Annotated[Optional[str], typer.Option(
    "--actuation", help="full or under (sets sim.options.actuation; picks the shipped "
    "artifacts) (default: the policy run's; full for the shipped ones).",
    show_default=False)]
HorizonOpt = Annotated[Optional[int], typer.Option(
    "--horizon", help="H, imagined steps (planner.options.horizon) (default: 2).",
    show_default=False)]
TrajectoriesOpt = Annotated[Optional[int], typer.Option(
    "--trajectories", help="N, imagined trajectories per state "
    "(planner.options.trajectories) (default: 1024).", show_default=False)]
ElitesOpt = Annotated[Optional[int], typer.Option(
    "--elites", help="E, best trajectories averaged (planner.options.elites) (default: 2).",
    show_default=False)]
EpisodesOpt = Annotated[Optional[int], typer.Option(
    "--episodes", help="Episodes per method (default: 20; 8 with the shipped artifacts).",
    show_default=False)]
NumEnvsOpt = Annotated[Optional[int], typer.Option(
    "--num-envs", help="Environment copies (default: 4).", show_default=False)]
VideoOpt = Annotated[bool, typer.Option(
    "--video", help="Write episode.gif (PPO left, PPO-MPC right, same start).")]


def plan_eval(
    object: ObjectOpt = None,
    actuation: ActuationOpt = None,
    policy_run: PolicyRunOpt = None,
    dynamics_run: DynamicsRunOpt = None,
    horizon: HorizonOpt = None,
    trajectories: TrajectoriesOpt = None,
    elites: ElitesOpt = None,
    episodes: EpisodesOpt = None,
    num_envs: NumEnvsOpt = None,
    video: VideoOpt = False,
    config: ConfigOpt = None, set_: SetOpt = None, run_dir: RunDirOpt = None,
    seed: SeedOpt = None, device: DeviceOpt = None, planner: PlannerOpt = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Run PPO and PPO-MPC on the same seeds, starts and goals; print the paper's table.

    The simulator and its options come from the policy run; --object and --set
    sim.options.NAME=VALUE lay changes over them. Without --policy-run and
    --dynamics-run it uses the shipped artifacts examples/pretrained/<object>-<actuation>/
    (root: $LOOKAHEAD_PRETRAINED if set; cube and full by default) with 8 episodes per
    method unless --episodes is given. PPO acts with its mean action
    (ppo_deterministic); PPO-MPC plans with the lookahead planner. Writes report.md,
    report.json, results.csv, episodes.csv and plan_eval.png (and episode.gif with
    --video) into the run directory.
    """
    session = session_from("plan-eval", config=config, set_=set_, run_dir=run_dir, seed=seed,
                           device=device, json_out=json_out, debug=debug, planner=planner)
    with session.guard():
        resolved = session.resolve(PlanEvalConfig, load_plugins=False, flags={
            "sim.options.object": object, "sim.options.actuation": actuation,
            "planner.options.horizon": horizon,
            "planner.options.trajectories": trajectories, "planner.options.elites": elites,
            "episodes": episodes, "num_envs": num_envs, "video": video or None})
        cfg = resolved.config
        if policy_run is None and dynamics_run is None:
            policy_run, dynamics_run = _shipped_runs(cfg)
        dev = runs.resolve_device(cfg.device)
        if cfg.threads is not None:
            torch.set_num_threads(cfg.threads)
        runs.seed_everything(cfg.seed)
        prun = load_policy_run(policy_run, dev)
        drun = load_dynamics_run(dynamics_run, dev)
        _merge_sim(cfg, prun.sim)
        # The value function was trained with the policy's discount: plan with it too,
        # unless the user set one (and only for planners that have the option).
        planner_options = registry.load("planner", cfg.planner.name).Options.model_fields
        trained_gamma = prun.policy_choice.options.get("gamma")
        if ("gamma" in planner_options and cfg.planner.options.get("gamma") is None
                and trained_gamma is not None):
            cfg.planner.options = {**cfg.planner.options, "gamma": trained_gamma}
        resolved = Resolved(cfg, {"sim": load_choice(cfg.sim, "sim"),
                                  "planner": load_choice(cfg.planner, "planner")})
        run = session.open_run(resolved, tag=str(cfg.sim.options.get("object", "")))
        run.add_plugin("policy", registry.find("policy", prun.policy_choice.name))
        run.add_plugin("dynamics", registry.find("dynamics", drun.choice.name))
        run.add_input("policy-run", prun.weights)
        run.add_input("dynamics-run", drun.weights)
        run.write_manifest("running")
        try:
            report, markdown = _run(cfg, resolved, prun, drun, dev, run)
        except KeyboardInterrupt:
            run.write_manifest("interrupted")
            raise
        session.finish(run, report, markdown)


def _shipped_runs(cfg: PlanEvalConfig) -> tuple[Path, Path]:
    """The shipped policy and dynamics runs of the configured object and actuation; lays
    :data:`SHIPPED_DEFAULTS` under what the user gave.

    Raises:
        UserError: the artifacts are missing (says which path and how to make them).
    """
    obj = cfg.sim.options.get("object") or SHIPPED_OBJECT
    act = cfg.sim.options.get("actuation") or SHIPPED_ACTUATION
    prun, drun = shipped(obj, act, "policy"), shipped(obj, act, "dynamics")
    for key, value in SHIPPED_DEFAULTS.items():
        if key not in cfg.model_fields_set:
            setattr(cfg, key, value)
    err_console.print(f"using the shipped artifacts in {prun.parent} ({cfg.episodes} "
                      "episodes per method); --policy-run and --dynamics-run take your own",
                      highlight=False, markup=False, soft_wrap=True)
    return prun, drun


def _merge_sim(cfg: PlanEvalConfig, trained: SimulatorChoice) -> None:
    """Lay the user's simulator settings over the policy run's."""
    name = cfg.sim.name or trained.name
    base = trained.options if name == trained.name else {}
    cfg.sim = SimOverride(name=name, options=deep_merge(base, cfg.sim.options))


def _run(cfg: PlanEvalConfig, resolved: Resolved, prun: Any, drun: Any,
         device: torch.device, run: runs.RunDir) -> tuple[dict[str, Any], str]:
    sim_factory, sim_opts = resolved.factory("sim"), resolved.options("sim")
    task = sim_factory.make_task(sim_opts)
    check_compatible(task, prun.policy, drun.model)
    described = sim_factory.describe(sim_opts)
    context = {"object": described.get("object"), "actuation": described.get("actuation")}
    trained_object = prun.sim.options.get("object")
    if trained_object is not None and context["object"] != trained_object:
        err_console.print(f"note: the policy was trained on {trained_object}; evaluating on "
                          f"{context['object']}", highlight=False)
    planner = resolved.factory("planner").create(
        resolved.options("planner"), task, prun.policy, drun.model, device, cfg.seed)
    controllers = [PolicyController(task, prun.policy, cfg.ppo_deterministic, name="ppo"),
                   PlannerController(planner, name="ppo-mpc")]
    results: dict[str, list] = {}
    timing: dict[str, tuple[float | None, float | None]] = {}
    env = checks.make_env(sim_factory, sim_opts, cfg.num_envs, cfg.seed)
    with _Progress(err_console, cfg.episodes) as progress:
        with env:
            for ctrl in controllers:
                results[ctrl.name] = evaluate(env, ctrl, cfg.episodes, cfg.seed, device,
                                              on_episode=progress.episode_callback(ctrl.name))
        max_steps = int(env.max_episode_steps)
        if cfg.timing_steps > 0 or cfg.video:
            one = checks.make_env(sim_factory, sim_opts, 1, cfg.seed)
            with one:
                for ctrl in controllers:
                    timing[ctrl.name] = (None, None)
                    if cfg.timing_steps > 0:
                        progress.phase(f"timing {ctrl.name} (1 env)")
                        timing[ctrl.name] = seconds_per_step(one, ctrl, cfg.timing_steps,
                                                             cfg.seed, device)
                if cfg.video:
                    progress.phase("recording video")
                    clips = [record_episode(one, c, cfg.seed, device, cfg.video_width,
                                            cfg.video_height, cfg.video_stride)
                             for c in controllers]
                    fps = max(1, round(1.0 / (one.control_dt * cfg.video_stride)))
                    write_video(side_by_side(*clips), run.file("episode.gif"), fps)
    rows = []
    for ctrl in controllers:
        sps, act = timing.get(ctrl.name, (None, None))
        rows.append(summarize(results[ctrl.name], method=ctrl.name, max_episode_steps=max_steps,
                              seconds_per_step=sps, controller_seconds_per_step=act,
                              **context))
    gain = paired_gain(results["ppo"], results["ppo-mpc"])
    runs.atomic_write_text(run.file("episodes.csv"), episodes_csv(results))
    runs.atomic_write_text(run.file("results.csv"), rows_csv(rows))
    from ..plots.evaluation import plot_evaluation

    what = (f"{context['object']} ({context['actuation']})" if context.get("object")
            else f"simulator '{cfg.sim.name}'")
    title = f"{what}: PPO vs PPO-MPC"
    plot_evaluation(rows, run.file("plan_eval.png"), title=title)
    popts = resolved.options("planner").model_dump(mode="json")
    settings = {"planner": cfg.planner.name, **popts, "episodes": cfg.episodes,
                "num_envs": cfg.num_envs, "seed": cfg.seed, "max_episode_steps": max_steps,
                "ppo_deterministic": cfg.ppo_deterministic, "timing_steps": cfg.timing_steps,
                "gamma_used": getattr(planner, "gamma", None),
                "torch_threads": torch.get_num_threads()}
    files = ["report.md", "results.csv", "episodes.csv", "plan_eval.png"]
    files += ["episode.gif"] if cfg.video else []
    report = {"rows": rows, "gain": gain, "settings": settings,
              "policy_run": str(prun.path), "dynamics_run": str(drun.path), "files": files}
    return report, _markdown(rows, gain, settings, title)


def _markdown(rows: list[dict], gain: dict, settings: dict, title: str) -> str:
    diff = gain["average_reward_difference"]
    lo, hi = diff["ci95"]
    pct = gain["average_reward_gain_pct"]
    ci = f" (95% CI {lo:.3f} to {hi:.3f})" if lo is not None else ""
    lines = [
        f"# plan-eval: {title}", "",
        f"H={settings.get('horizon')}, N={settings.get('trajectories')}, "
        f"E={settings.get('elites')}, {settings['episodes']} episodes per method on the "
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
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TimeElapsedColumn(), console=console, transient=False)
        self.tasks: dict[str, Any] = {}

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


def write_video(frames: Sequence[np.ndarray], path: Path, fps: int) -> None:
    """Write a GIF through ``lookahead_cli.video.write_video`` (imageio if it is absent)."""
    try:
        from ..video import write_video as _write
    except ImportError:
        _write = None
    if _write is not None:
        _write(list(frames), path, fps)
        return
    import imageio.v3 as iio

    with runs.atomic_path(Path(path)) as tmp:
        iio.imwrite(tmp, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
