"""The train-policy stage: a policy and value function trained on a simulator.

The run directory (see :mod:`lookahead_cli.artifacts`) gets ``policy/`` (the final
policy), ``checkpoints/`` (``step_<N>``, ``last``, ``best``), ``metrics.jsonl``,
``tensorboard/``, ``learning_curve.png``, ``report.json``/``report.md`` and, with
``keep_transitions``, ``transitions.h5`` (``transitions-<step>.h5`` for each resumed
session). ``resume`` continues a run from its last checkpoint with the run's own config
as the lowest layer; only the fields in :data:`RESUMABLE_CHANGES` may change.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, model_validator

from .. import checks, layouts, runs, training
from .. import config as cfgmod
from ..config import CommandConfig, PolicyChoice, SimulatorChoice
from ..console import err_console
from ..contracts import (
    CurriculumEnv,
    Demonstrations,
    PolicyPlugin,
    StartStateEnv,
    Task,
    TrainingOutcome,
    VectorEnv,
)
from ..errors import UserError
from ..task.curriculum import WIDEST, GoalCurriculumOptions
from ..task.demo_starts import (
    DemoStartOptions,
    TeacherStarts,
    concatenate,
    hindsight_pairs,
    read_teacher_starts,
    relabeled_starts,
)
from .base import Layers, StageReport, finish_run, open_run, with_plugins

COMMAND = "train-policy"

#: Fields a resumed run may change; any other difference from the run's config is refused.
RESUMABLE_CHANGES = {"steps", "device", "torch_threads", "keep_transitions",
                     "max_transitions", "print_every_s"}
#: Curriculum fields a resumed run may change (its pace, not its goal families): the
#: curriculum continues from the checkpoint's stage and width under the new bars.
RESUMABLE_CURRICULUM = {"promote_at", "demote_at", "window", "angle_step"}
#: Teacher-start fields a resumed run may change (the schedule's pace).
RESUMABLE_DEMO_STARTS = {"widen_at", "window", "lookback_step"}
#: The config sections whose listed fields may change on resume.
_RESUMABLE_PARTS = {"curriculum": RESUMABLE_CURRICULUM, "demo_starts": RESUMABLE_DEMO_STARTS}


class TrainPolicyConfig(CommandConfig):
    """Config of ``train-policy``."""

    sim: SimulatorChoice = Field(default_factory=SimulatorChoice, description="Simulator.")
    policy: PolicyChoice = Field(default_factory=PolicyChoice, description="Policy plugin.")
    num_envs: int = Field(16, gt=0, description="Environment copies stepped together.")
    steps: int = Field(2_000_000, gt=0, description="Environment steps to train for, "
                       "summed over copies.")
    keep_transitions: bool = Field(True, description="Write the training transitions to "
                                   "transitions.h5 in the run directory for fit-dynamics.")
    max_transitions: int | None = Field(None, gt=0, description="Keep at most this many "
                                        "training transitions (None: all of them).")
    torch_threads: int | None = Field(
        1, gt=0, description="torch intra-op threads of the learner process (None: torch's "
        "default, one per core). 1 on CPU: the simulator's workers and the learner take "
        "turns for the cores.",
    )
    print_every_s: float = Field(30.0, gt=0, description="Seconds between progress lines "
                                 "when stderr is not a terminal (background runs).")
    demos: Path | None = Field(
        None, description="A transition dataset (HDF5) of a teacher, e.g. `collect "
        "--dynamics-run` with the simulator-backed oracle, for a policy plugin that "
        "learns from demonstrations (ppo: behaviour cloning before and during PPO, "
        "policy.options.bc_*). Its layout must be the simulator's.",
    )
    max_demos: int = Field(200_000, gt=0, description="Use at most this many rows of "
                           "--demos (the first ones).")
    init_from: Path | None = Field(
        None, description="Start from another run's networks (warm start, fine-tuning): a "
        "train-policy run directory (its policy/, else its last checkpoint) or a policy or "
        "checkpoint directory, for a policy plugin that warm-starts. Weights and "
        "normalisers come from there; the optimiser, learning-rate schedule, counters and "
        "curriculum start fresh under this run's config. Its layout must be the "
        "simulator's; its network sizes must be this run's.",
    )
    curriculum: GoalCurriculumOptions = Field(
        default_factory=GoalCurriculumOptions, description="Goal curriculum for training "
        "(a simulator that offers it: goals near the object's orientation, widening as "
        "more are reached; lookahead_cli.task.curriculum). Evaluation, collection and "
        "planning never use it: they see the task's own goals.",
    )
    demo_starts: DemoStartOptions = Field(
        default_factory=DemoStartOptions, description="Training episodes that start "
        "where the --demos teacher stood shortly before it reached a goal, with that goal "
        "(lookahead_cli.task.demo_starts). Evaluation, collection and planning start "
        "from spawns.",
    )

    @model_validator(mode="after")
    def _starts_need_demos(self) -> TrainPolicyConfig:
        if self.demo_starts.share > 0 and self.demos is None:
            raise ValueError("demo_starts.share needs --demos (the teacher's transitions "
                             "it starts episodes from)")
        return self


def _resume_config(resume: Path, run_dir: Path | None) -> Path:
    path = runs.require_run_dir(resume, "--resume")
    if run_dir is not None and Path(run_dir).resolve() != path.resolve():
        raise UserError("--resume continues the run in its own directory; drop --run-dir")
    return path


def _check_unchanged(saved: dict[str, Any], cfg: TrainPolicyConfig) -> None:
    new = cfg.model_dump(mode="json")
    allowed = ", ".join([*sorted(RESUMABLE_CHANGES),
                         *(f"{part}.{k}" for part, keys in _RESUMABLE_PARTS.items()
                           for k in sorted(keys))])
    pairs = [(key, saved[key], value) for key, value in new.items()
             if key not in RESUMABLE_CHANGES and key in saved and key not in _RESUMABLE_PARTS]
    for part, keys in _RESUMABLE_PARTS.items():
        old_part = saved.get(part) or {}
        pairs += [(f"{part}.{key}", old_part[key], value) for key, value in new[part].items()
                  if key not in keys and key in old_part]
    for key, old, value in pairs:
        if old != value:
            raise UserError(f"--resume: '{key}' differs from the run's config "
                            f"({old!r} -> {value!r}); a resumed run keeps its config "
                            f"except {allowed}")


def _markdown(report: dict[str, Any]) -> str:
    def f(key: str, spec: str = ".3f") -> str:
        v = report.get(key)
        return "-" if v is None else format(v, spec)

    return "\n".join([
        f"# train-policy: {report['status']}",
        "",
        "| steps | wall clock (s) | steps/s | episode reward | average reward | "
        "consecutive successes | episode length |",
        "|---|---|---|---|---|---|---|",
        f"| {report['steps']} | {f('wall_s', '.0f')} | {f('steps_per_s', '.0f')} | "
        f"{f('episode_reward')} | {f('average_reward')} | {f('consecutive_successes')} | "
        f"{f('episode_length', '.1f')} |",
        "",
        f"Policy: `{report['policy']}`; checkpoints: `{report['checkpoints']}`.",
    ])


def resolve(layers: Layers, resume: Path | None = None) -> TrainPolicyConfig:
    """train-policy's config from its sources (plugins not loaded yet); to continue
    ``resume``, that run's own config is the lowest layer.

    Raises:
        UserError: a file, path or value that fails; ``resume`` is not a train-policy run.
    """
    if resume is not None:
        path = runs.require_run_dir(resume, "--resume")
        training_config_of(path)
        layers = layers.under(path / "config.yaml")
    return layers.resolve(TrainPolicyConfig, load_plugins=False).config


def train_policy(cfg: TrainPolicyConfig, run_dir: Path | None = None,
                 resume: Path | None = None) -> StageReport:
    """Train a policy and value function (e.g. on the RH8DR hand and a cube).

    Args:
        cfg: the config (with ``resume``: the run's own, as :func:`resolve` lays it, with
            only :data:`RESUMABLE_CHANGES` changed).
        run_dir: where the run writes (not with ``resume``).
        resume: a train-policy run directory to continue from its last checkpoint.

    Raises:
        UserError: a config that fails, or a resume that changes a fixed field.
        KeyboardInterrupt: Ctrl-C before the policy could be saved.
    """
    saved: dict[str, Any] | None = None
    if resume is not None:
        resume = _resume_config(resume, run_dir)
        training_config_of(resume)
        saved = cfgmod.resolve(TrainPolicyConfig, [resume / "config.yaml"]).config \
            .model_dump(mode="json")
        run_dir = resume
    resolved = with_plugins(cfg)
    resume_from, start_step = None, 0
    if resume is not None and saved is not None:
        _check_unchanged(saved, cfg)
        resume_from = training.find_resume_checkpoint(resume)
        start_step = training.checkpoint_step(resume_from)
    # a simulator that cannot build its task, or demonstrations that do not fit it, fail
    # here, before a run directory exists
    task = resolved.factory("sim").make_task(resolved.options("sim"))
    demos = load_demonstrations(cfg, task, resolved.factory("policy"))
    starts = load_demo_starts(cfg, task)
    # a resumed run continues from its own checkpoint: its source need not exist any more
    init_from = warm_start_source(cfg, task, resolved.factory("policy")) if resume is None \
        else None
    old_manifest = _read_json(resume / "manifest.json") if resume is not None else {}
    run = open_run(COMMAND, resolved, run_dir,
                   tag=str(cfg.sim.options.get("object", cfg.sim.name)))
    if resume_from is not None:
        run.note(resumed_from=str(resume_from), resumed_at_step=start_step,
                 first_started=old_manifest.get("first_started", old_manifest.get("started")))
        training.trim_metrics(run, start_step)
        err_console.print(f"resuming from {resume_from} at step {start_step}",
                          highlight=False, soft_wrap=True)
    try:
        if cfg.demos is not None:
            run.add_input("demos", cfg.demos)
        if init_from is not None:
            run.add_input("init_from", init_from)
        report = _train(run, resolved, cfg, resume_from, start_step, demos, init_from,
                        starts)
    except KeyboardInterrupt:
        run.write_manifest("interrupted")
        raise
    except BaseException:
        run.write_manifest("failed")  # the reason: runs.recording_failures
        raise
    if report["status"] == "stopped":
        err_console.print(
            f"stopped at step {report['steps']}: checkpoint saved; continue with "
            f"`lookahead train-policy --resume {run.path}`", highlight=False, soft_wrap=True)
    return finish_run(run, report, _markdown(report), status=report["status"])


def start_curriculum(env: VectorEnv, options: GoalCurriculumOptions, sim: str) -> None:
    """Start the goal curriculum on ``env``.

    Raises:
        UserError: the simulator offers no curriculum.
    """
    if not isinstance(env, CurriculumEnv):
        raise UserError(f"curriculum.enabled: simulator '{sim}' offers no goal curriculum")
    # the goal window matters only while there are goal stages to widen (or a tolerance
    # to tighten)
    only_task_goals = (options.stages == ["any"] and options.start_angle >= WIDEST
                       and options.start_tolerance is None)
    windows = [] if only_task_goals else [("curriculum.window", options.window)]
    if options.schedule.option is not None:
        windows.append(("curriculum.schedule.window", options.schedule.window))
    for name, window in windows:
        if window < env.num_envs:
            err_console.print(
                f"warning: {name} {window} is below num_envs {env.num_envs}: copies that "
                "reach the time limit together fill the window with misses in one step, "
                "so the level swings (docs/training.md, *Turning the object*)",
                highlight=False, soft_wrap=True)
    env.set_curriculum(options)


def load_demonstrations(cfg: TrainPolicyConfig, task: Task,
                        learner: PolicyPlugin) -> Demonstrations | None:
    """The rows of ``cfg.demos`` for the policy plugin ``learner`` (``None``: no demos).

    Raises:
        UserError: the plugin does not learn from demonstrations, the file cannot be
            read, or its layout differs from the task's (both layouts in the line).
    """
    if cfg.demos is None:
        return None
    if not learner.learns_from_demonstrations:
        if cfg.demo_starts.share > 0:  # the demos serve the starts alone
            return None
        raise UserError(f"demos: policy plugin '{cfg.policy.name}' does not learn from "
                        "demonstrations")
    from ..data.reader import open_dataset

    with open_dataset(cfg.demos, "demos") as ds:
        layouts.require_match(layouts.FullLayout.of_task(task, cfg.sim.name),
                              layouts.FullLayout.from_attrs(ds.attrs),
                              f"simulator '{cfg.sim.name}'", f"demos {cfg.demos}")
        rows = min(ds.num_transitions, cfg.max_demos)
        if rows == 0:
            raise UserError(f"demos: {cfg.demos} holds no transitions")
        data = ds.read(0, rows, ("state", "goal", "action", "next_state", "terminated"))
        episode_end = np.zeros(rows, bool)
        last = ds.starts + ds.lengths - 1
        episode_end[last[last < rows]] = True
        episode_end[rows - 1] = True  # the rows kept end there
    return Demonstrations(np.asarray(data["state"], np.float32),
                          np.asarray(data["goal"], np.float32),
                          np.clip(np.asarray(data["action"], np.float32), -1.0, 1.0),
                          str(cfg.demos), np.asarray(data["next_state"], np.float32),
                          np.asarray(data["terminated"], bool), episode_end)


def load_demo_starts(cfg: TrainPolicyConfig, task: Task) -> TeacherStarts | None:
    """The states and goals ``demo_starts`` starts episodes from: the rows of
    ``cfg.demos`` within ``lookback`` steps before a goal the teacher reached (``None``:
    ``share`` 0).

    Raises:
        UserError: the file cannot be read, its layout differs from the task's, or the
            teacher reached no goal in it.
    """
    if cfg.demo_starts.share <= 0 or cfg.demos is None:
        return None
    from ..data.reader import open_dataset

    with open_dataset(cfg.demos, "demos") as ds:
        layouts.require_match(layouts.FullLayout.of_task(task, cfg.sim.name),
                              layouts.FullLayout.from_attrs(ds.attrs),
                              f"simulator '{cfg.sim.name}'", f"demos {cfg.demos}")
    starts = read_teacher_starts(cfg.demos, cfg.demo_starts.lookback)
    if not len(starts):
        raise UserError(f"demo_starts: the teacher in {cfg.demos} reached no goal, so "
                        "there is no state to start from")
    if cfg.demo_starts.hindsight > 0:
        starts = concatenate([starts, read_hindsight_starts(cfg.demos, cfg.demo_starts,
                                                            cfg.seed, task)])
    return starts


def read_hindsight_starts(path: Path, options: DemoStartOptions, seed: int,
                          task: Task) -> TeacherStarts:
    """``options.hindsight`` pairs per row of the teacher's file: its states with the
    goals its later states achieved
    (:func:`~lookahead_cli.task.demo_starts.hindsight_pairs`, drawn with ``seed``)."""
    from ..data.reader import open_dataset
    from ..data.schema import END_TERMINATED

    with open_dataset(path, "demos") as ds:
        data = ds.read(0, ds.num_transitions, ("state", "next_state"))
        rows, goal_rows = hindsight_pairs(ds.starts, ds.lengths, ds.ends == END_TERMINATED,
                                          options.lookback, options.hindsight, seed)
    return relabeled_starts(data["state"], data["next_state"], rows, goal_rows, task)


def warm_start_source(cfg: TrainPolicyConfig, task: Task,
                      learner: PolicyPlugin) -> Path | None:
    """The policy directory ``cfg.init_from`` names (``None``: no warm start).

    A run directory stands for its ``policy/`` (a finished run) or else its last
    checkpoint; a policy or checkpoint directory stands for itself, and the run it lies in
    (``RUN/policy``, ``RUN/checkpoints/NAME``) gives the layout to check.

    Raises:
        UserError: the plugin does not warm-start, the path does not exist or holds no
            policy, or the run's layout differs from the task's (both layouts in the line).
    """
    if cfg.init_from is None:
        return None
    if not learner.warm_starts:
        raise UserError(f"init_from: policy plugin '{cfg.policy.name}' cannot start from "
                        "another run's networks")
    path = Path(cfg.init_from)
    if not path.is_dir():
        raise UserError(f"init_from: {path} is not a directory (give a train-policy run, "
                        "its policy/ or one of its checkpoints)")
    if (path / "config.yaml").is_file():
        run_dir = path
        policy_dir = path / "policy" if (path / "policy").is_dir() else \
            training.find_resume_checkpoint(path, "init_from")
    else:
        policy_dir = path
        run_dir = path.parent if path.parent.name != "checkpoints" else path.parent.parent
    recorded = layouts.read_run_layout(run_dir)
    if recorded is not None:
        layouts.require_match(layouts.FullLayout.of_task(task, cfg.sim.name), recorded,
                              f"simulator '{cfg.sim.name}'", f"init_from run {run_dir}")
    return policy_dir


def training_config_of(path: Path) -> dict[str, Any]:
    """The saved config of a train-policy run, as a plain dict."""
    from ..artifacts import read_run_config

    data = read_run_config(path)
    if "policy" not in data or "sim" not in data:
        raise UserError(f"--resume: {path} is not a train-policy run")
    return data


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _transitions_path(run: runs.RunDir, cfg: TrainPolicyConfig, start_step: int) -> Path | None:
    if not cfg.keep_transitions:
        return None
    first = run.file("transitions.h5")
    return first if start_step == 0 and not first.exists() else run.file(
        f"transitions-{start_step:012d}.h5")


def _train(run: runs.RunDir, resolved: Any, cfg: TrainPolicyConfig,
           resume_from: Path | None, start_step: int,
           demos: Demonstrations | None, init_from: Path | None,
           starts: TeacherStarts | None = None) -> dict[str, Any]:
    device = runs.resolve_device(cfg.device)
    runs.set_torch_threads(cfg.torch_threads)
    runs.seed_everything(cfg.seed)
    sim_factory, sim_opts = resolved.factory("sim"), resolved.options("sim")
    pol_factory, pol_opts = resolved.factory("policy"), resolved.options("policy")
    attrs = {"source": "train-policy", "simulator": cfg.sim.name,
             "sim_options": cfg.sim.options, "seed": cfg.seed, "policy": cfg.policy.name,
             "run_dir": str(run.path), "start_step": start_step}
    tpath = _transitions_path(run, cfg, start_step)
    # the stop flag is set before the simulator starts, so that worker processes forked
    # from here inherit its handler and a Ctrl-C does not kill them mid-step
    with (runs.StopFlag() as stop,
          checks.make_env(sim_factory, sim_opts, cfg.num_envs, cfg.seed) as env,
          training.transition_sink(tpath, env.task.layout, env.task.action_size,
                                   env.task.goal_size, env.num_envs, attrs,
                                   cfg.max_transitions) as sink,
          training.TrainingMonitor(run, cfg.steps, start_step, err_console,
                                   print_every_s=cfg.print_every_s) as monitor):
        layouts.write_run_layout(run.path, layouts.FullLayout.of_task(env.task, cfg.sim.name))
        if cfg.curriculum.enabled:
            start_curriculum(env, cfg.curriculum, cfg.sim.name)
        if starts is not None:
            if not isinstance(env, StartStateEnv):
                raise UserError(f"demo_starts.share: simulator '{cfg.sim.name}' cannot "
                                "start episodes from given states")
            env.set_start_states(starts, cfg.demo_starts)
        ctx = training.make_context(run, cfg.steps, device, cfg.seed, resume_from, monitor,
                                    stop, sink, init_from)
        ctx.demonstrations = demos
        policy = checks.call(checks.label_of(pol_factory), "train()", pol_factory.train,
                             env, pol_opts, ctx)
        policy.save(run.file("policy"))
        wall, sps = monitor.elapsed_s, monitor.steps_per_s
        last = dict(monitor.last)
    curve = monitor.plot()
    outcome = policy if isinstance(policy, TrainingOutcome) else None
    status = (outcome.status if outcome else None) or "finished"
    steps_done = int((outcome.trained_steps if outcome else 0) or monitor.step)
    report: dict[str, Any] = {
        "status": status, "steps": steps_done, "start_step": start_step,
        "wall_s": wall, "steps_per_s": sps,
        **{k: last.get(k) for k in ("episode_reward", "average_reward",
                                    "consecutive_successes", "episode_length", "episodes")},
        "policy": str(run.file("policy")), "checkpoints": str(run.file("checkpoints")),
        "learning_curve": str(curve) if curve else None,
        "transitions": str(tpath) if tpath is not None and tpath.exists() else None,
    }
    return report
