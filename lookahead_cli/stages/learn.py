"""The learning benchmark: goals per episode against samples, for one or more training runs.

Each numbered checkpoint a train-policy run kept (``checkpoints/step_<N>``) is loaded as
a policy and played deterministically (the mean action) on the same starts and goals for
every checkpoint and every run (:func:`lookahead_cli.evaluation.evaluate`): on the
run's task with its own goals (the paper's, unless the run's simulator options say
otherwise), and, for a run trained with a goal curriculum, also on the curriculum's
goals as they stood at that checkpoint (frozen: evaluation never promotes). Recipes are
then compared at equal samples in one table and one plot.

Each checkpoint's result is kept in ``<run>/learn/<checkpoint>-<key>.json`` (``key``:
a digest of the evaluation settings), so that a rerun, or a run that has since trained
further, evaluates only the new checkpoints.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import torch
from pydantic import Field

from .. import checks, registry, runs
from ..artifacts import read_run_config
from ..config import (
    CommandConfig,
    PolicyChoice,
    SimOverride,
    SimulatorChoice,
    lay_sim_over,
    load_choice,
)
from ..console import err_console
from ..contracts import CurriculumEnv, StartStateEnv
from ..errors import UserError
from ..evaluation import EpisodeResult, PolicyController, evaluate, summarize
from ..task.curriculum import GoalCurriculumOptions
from ..task.demo_starts import DemoStartOptions, TeacherStarts, read_teacher_starts
from .base import Layers, StageReport, finish_run, open_run

COMMAND = "benchmark-learn"

#: A window no evaluation fills: a frozen curriculum never promotes.
_FROZEN_WINDOW = 1 << 40


class LearnBenchConfig(CommandConfig):
    """Config of ``benchmark learn``."""

    runs: list[Path] = Field(default_factory=list, description="train-policy run "
                             "directories whose numbered checkpoints are evaluated.")
    sim: SimOverride = Field(default_factory=SimOverride, description="Simulator settings "
                             "laid over each run's (e.g. sim.options.task.spawn_mode).")
    episodes: int = Field(16, gt=0, description="Evaluation episodes per checkpoint and "
                          "goal set (the same starts for every checkpoint and run).")
    num_envs: int = Field(8, gt=0, description="Environment copies stepped together.")
    every: int = Field(1, gt=0, description="Evaluate every k-th numbered checkpoint "
                       "(the last one kept is always evaluated).")
    budget: int | None = Field(None, gt=0, description="Only checkpoints at or below this "
                               "many samples (compares recipes at equal budgets).")
    curriculum_goals: bool = Field(True, description="Also evaluate a curriculum run on "
                                   "its curriculum's goals at each checkpoint.")
    teacher_starts: bool = Field(True, description="Also evaluate a run trained with "
                                 "demo_starts from its teacher's states, every episode, "
                                 "within the window its schedule had at each checkpoint.")
    torch_threads: int | None = Field(1, gt=0, description="torch intra-op threads (None: "
                                      "torch's default).")


def checkpoint_steps(run: Path) -> list[tuple[int, Path]]:
    """``(step, directory)`` of a run's numbered checkpoints, in step order."""
    found = []
    for path in (Path(run) / "checkpoints").glob("step_*"):
        try:
            found.append((int(path.name.removeprefix("step_")), path))
        except ValueError:
            continue
    return sorted(found)


def _pick(found: list[tuple[int, Path]], every: int, budget: int | None
          ) -> list[tuple[int, Path]]:
    kept = [f for f in found if budget is None or f[0] <= budget]
    picked = kept[::-1][::every][::-1]  # every k-th counted back from the last
    return picked


def _frozen(curriculum: dict[str, Any]) -> GoalCurriculumOptions:
    """The run's curriculum held at a level: no promotion (of its goals or its
    simulator-option schedule), and episodes from spawns only, on the schedule's current
    value (restarts and reviews of earlier values are a training distribution, never
    evaluated)."""
    schedule = {**(curriculum.get("schedule") or {}), "window": _FROZEN_WINDOW,
                "review_share": 0.0}
    return GoalCurriculumOptions.model_validate(
        {**curriculum, "window": _FROZEN_WINDOW, "restarts": {"share": 0.0},
         "schedule": schedule})


def _level_name(options: GoalCurriculumOptions, level: dict[str, float]) -> str:
    """A frozen level's stage, and the value of its schedule's option where it has one
    (``any (rounding 0.25)``)."""
    name = options.stages[int(level["curriculum_stage"])]
    option = options.schedule.option
    if option is None:
        return name
    return f"{name} ({option} {level[f'curriculum_{option}']:g})"


def _summary(stats: list[EpisodeResult], max_steps: int) -> dict[str, Any]:
    row = summarize(stats, method="ppo", max_episode_steps=max_steps)
    return {"goals_per_episode": row["consecutive_successes"],
            "goals_ci95": row["consecutive_successes_ci95"],
            "episode_length": row["episode_length"], "fall_rate": row["fall_rate"],
            "average_reward": row["average_reward"]["mean"],
            "closest_approach": (row["closest_approach"] or {}).get("median")}


class _RunEval:
    """What evaluating one run's checkpoints needs: its policy plugin and simulator."""

    def __init__(self, path: Path, cfg: LearnBenchConfig) -> None:
        runs.require_run_dir(path, "--run", must_have="checkpoints")
        saved = read_run_config(path)
        if "policy" not in saved or "sim" not in saved:
            raise UserError(f"{path} is not a train-policy run (no policy/sim in config)")
        self.path = Path(path)
        self.policy_choice = PolicyChoice.model_validate(saved["policy"])
        self.factory = registry.load("policy", self.policy_choice.name)
        self.sim = lay_sim_over(SimulatorChoice.model_validate(saved["sim"]), cfg.sim)
        _entry, self.sim_factory, self.sim_options = load_choice(self.sim, "sim")
        self.curriculum: dict[str, Any] = saved.get("curriculum") or {}
        self.uses_curriculum = bool(self.curriculum.get("enabled"))
        starts = saved.get("demo_starts") or {}
        self.demo_starts = (DemoStartOptions.model_validate(starts)
                            if starts.get("share", 0) > 0 and saved.get("demos") else None)
        self.demos = Path(saved["demos"]) if self.demo_starts is not None else None
        self._teacher: TeacherStarts | None = None
        # "results": the version of what a cached result holds (2: closest approach)
        settings = {"episodes": cfg.episodes, "num_envs": cfg.num_envs, "seed": cfg.seed,
                    "sim": self.sim.model_dump(mode="json"), "results": 2}
        self.key = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:10]

    def cached(self, name: str) -> Path:
        return self.path / "learn" / f"{name}-{self.key}.json"

    def teacher(self) -> TeacherStarts:
        """The teacher's states the run started episodes from (read once).

        Raises:
            UserError: the run's --demos file is unreadable or gone.
        """
        if self.demo_starts is None or self.demos is None:
            raise UserError(f"{self.path} was not trained with demo_starts")
        if self._teacher is None:
            self._teacher = read_teacher_starts(self.demos, self.demo_starts.lookback,
                                                "the run's demos")
        return self._teacher


def _load_policy(run: _RunEval, directory: Path, device: torch.device) -> Any:
    try:
        policy = run.factory.load(directory, device)
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise UserError(f"cannot load the policy checkpoint {directory}: {exc}") from exc
    return checks.checked_policy(policy, checks.label_of(run.factory))


def _trainer_curriculum(directory: Path) -> dict[str, Any]:
    try:
        return json.loads((directory / "trainer.json").read_text()).get("curriculum") or {}
    except (OSError, json.JSONDecodeError):
        return {}


def _evaluate_checkpoint(run: _RunEval, step: int, directory: Path, cfg: LearnBenchConfig,
                         device: torch.device) -> dict[str, Any]:
    policy = _load_policy(run, directory, device)
    task = run.sim_factory.make_task(run.sim_options)
    ctrl = PolicyController(task, policy, True, "ppo")
    row: dict[str, Any] = {"run": str(run.path), "checkpoint": directory.name, "step": step}
    with checks.make_env(run.sim_factory, run.sim_options, cfg.num_envs, cfg.seed) as env:
        row["task"] = _summary(evaluate(env, ctrl, cfg.episodes, cfg.seed, device),
                               int(env.max_episode_steps))
    state = _trainer_curriculum(directory)
    if cfg.curriculum_goals and run.uses_curriculum and state:
        with checks.make_env(run.sim_factory, run.sim_options, cfg.num_envs, cfg.seed) as env:
            if not isinstance(env, CurriculumEnv):
                raise UserError(f"{run.path} was trained with a curriculum that simulator "
                                f"'{run.sim.name}' does not offer")
            frozen = _frozen(run.curriculum)
            env.set_curriculum(frozen)
            try:
                env.load_curriculum_state(state)
            except ValueError as err:  # a checkpoint copied beside another run's config
                raise UserError(f"{directory}: {err}; its run's config.yaml names a "
                                "different curriculum") from err
            level = env.curriculum_metrics()
            row["curriculum"] = {**_summary(evaluate(env, ctrl, cfg.episodes, cfg.seed,
                                                     device), int(env.max_episode_steps)),
                                 "stage": int(level["curriculum_stage"]),
                                 "stage_name": _level_name(frozen, level),
                                 "max_angle": level["curriculum_max_angle"]}
    if cfg.teacher_starts and run.demo_starts is not None:
        row["teacher"] = _evaluate_from_teacher(run, ctrl, state, cfg, device)
    return row


def _evaluate_from_teacher(run: _RunEval, ctrl: PolicyController, state: dict[str, Any],
                           cfg: LearnBenchConfig, device: torch.device) -> dict[str, Any]:
    """Every episode from the run's teacher starts, within the window its schedule had at
    the checkpoint (frozen), each as long as in training."""
    teacher = run.teacher()
    frozen = DemoStartOptions.model_validate(
        {**(run.demo_starts.model_dump() if run.demo_starts else {}),
         "share": 1.0, "window": _FROZEN_WINDOW})
    with checks.make_env(run.sim_factory, run.sim_options, cfg.num_envs, cfg.seed) as env:
        if not isinstance(env, StartStateEnv) or not isinstance(env, CurriculumEnv):
            raise UserError(f"{run.path} was trained with demo_starts that simulator "
                            f"'{run.sim.name}' cannot evaluate")
        env.set_start_states(teacher, frozen)
        if state.get("demo_starts"):
            env.load_curriculum_state({"demo_starts": state["demo_starts"]})
        lookback = env.curriculum_metrics()["demo_start_lookback"]
        stats = evaluate(env, ctrl, cfg.episodes, cfg.seed, device)
    return {**_summary(stats, int(env.max_episode_steps)), "lookback": lookback}


def learn_benchmark(layers: Layers, run_dir: Path | None = None) -> StageReport:
    """Evaluate the numbered checkpoints of training runs; goals per episode by samples.

    Writes report.md, report.json, learn.csv and learn.png into the run directory.

    Raises:
        UserError: no run, a directory that is no train-policy run, or a run without
            numbered checkpoints.
    """
    resolved = layers.resolve(LearnBenchConfig, load_plugins=False)
    cfg: LearnBenchConfig = resolved.config
    if not cfg.runs:
        raise UserError("benchmark learn: give at least one train-policy run directory")
    device = runs.resolve_device(cfg.device)
    runs.set_torch_threads(cfg.torch_threads)
    evals = [_RunEval(Path(p), cfg) for p in cfg.runs]
    plan = []
    for ev in evals:
        picked = _pick(checkpoint_steps(ev.path), cfg.every, cfg.budget)
        if not picked:
            raise UserError(f"{ev.path}: no numbered checkpoints (checkpoints/step_*)"
                            + (f" at or below {cfg.budget} samples" if cfg.budget else ""))
        plan.extend((ev, step, path) for step, path in picked)
    run = open_run(COMMAND, resolved, run_dir)
    rows: list[dict[str, Any]] = []
    try:
        for i, (ev, step, path) in enumerate(plan):
            cached = _read_cache(ev.cached(path.name))
            if cached is not None:
                rows.append(cached)
                continue
            err_console.print(f"[{i + 1}/{len(plan)}] {ev.path.name} {path.name}",
                              highlight=False)
            row = _evaluate_checkpoint(ev, step, path, cfg, device)
            runs.atomic_write_json(ev.cached(path.name), row)
            rows.append(row)
    except KeyboardInterrupt:
        run.write_manifest("interrupted")
        raise
    runs.atomic_write_text(run.file("learn.csv"), _csv(rows))
    plot = _plot(rows, run.file("learn.png"))
    data = {"rows": rows, "plot": str(plot) if plot else None,
            "best": _best(rows)}
    return finish_run(run, data, _markdown(rows, cfg))


def _read_cache(path: Path) -> dict[str, Any] | None:
    """A checkpoint's cached result, or ``None`` (missing or unreadable: evaluate again)."""
    try:
        row = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return row if isinstance(row, dict) and "task" in row else None


def _best(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Each run's checkpoint with the most goals per episode on the task's goals."""
    best: dict[str, Any] = {}
    for r in rows:
        g = r["task"]["goals_per_episode"]
        if r["run"] not in best or g > best[r["run"]]["goals_per_episode"]:
            best[r["run"]] = {"checkpoint": r["checkpoint"], "step": r["step"],
                              "goals_per_episode": g}
    return best


def _fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v,
                                                                                            spec)


def _markdown(rows: list[dict[str, Any]], cfg: LearnBenchConfig) -> str:
    lines = [
        "# benchmark learn: goals per episode against samples",
        "",
        f"Deterministic policy, {cfg.episodes} episodes per checkpoint (same starts), "
        f"seed {cfg.seed}. *task*: the run's task and goals; *curriculum*: the "
        "curriculum's goals at that checkpoint (frozen); *teacher*: every episode from "
        "the run's demo_starts within the window (steps before the teacher's success) "
        "its schedule had at that checkpoint. *closest*: the median over episodes of the "
        "closest approach (rad) to the last goal, the one not reached (0 for an episode "
        "that ended on a success): how near a policy that reaches few goals comes.",
        "",
        "| run | samples | task goals/ep | 95% CI | falls | closest (rad) | curriculum stage "
        "| widest (rad) | curriculum goals/ep | teacher window | teacher goals/ep |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        t, c, d = r["task"], r.get("curriculum"), r.get("teacher")
        lo, hi = t["goals_ci95"]
        lines.append(
            f"| {Path(r['run']).name} | {r['step']:,} | {_fmt(t['goals_per_episode'])} | "
            f"[{_fmt(lo)}, {_fmt(hi)}] | {_fmt(t['fall_rate'])} | "
            f"{_fmt(t.get('closest_approach'))} | "
            f"{c['stage_name'] if c else '-'} | {_fmt(c['max_angle']) if c else '-'} | "
            f"{_fmt(c['goals_per_episode']) if c else '-'} | "
            f"{_fmt(d['lookback'], '.0f') if d else '-'} | "
            f"{_fmt(d['goals_per_episode']) if d else '-'} |")
    return "\n".join(lines)


def _blank(v: Any) -> Any:
    return "" if v is None else v


def _csv(rows: list[dict[str, Any]]) -> str:
    head = ("run,checkpoint,step,task_goals_per_episode,task_episode_length,task_fall_rate,"
            "task_closest_approach,curriculum_stage,curriculum_max_angle,curriculum_goals_per_episode,"
            "teacher_lookback,teacher_goals_per_episode")
    out = [head]
    for r in rows:
        t, c, d = r["task"], r.get("curriculum") or {}, r.get("teacher") or {}
        out.append(",".join(str(v) for v in (
            r["run"], r["checkpoint"], r["step"], t["goals_per_episode"], t["episode_length"],
            t["fall_rate"], _blank(t.get("closest_approach")), c.get("stage_name", ""),
            c.get("max_angle", ""),
            c.get("goals_per_episode", ""), d.get("lookback", ""),
            d.get("goals_per_episode", ""))))
    return "\n".join(out) + "\n"


def _plot(rows: list[dict[str, Any]], path: Path) -> Path | None:
    if not rows:
        return None
    import matplotlib.pyplot as plt

    from ..plots import save_figure

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, name in enumerate(dict.fromkeys(r["run"] for r in rows)):
        mine = sorted((r for r in rows if r["run"] == name), key=lambda r: r["step"])
        color = f"C{i}"
        ax.plot([r["step"] for r in mine], [r["task"]["goals_per_episode"] for r in mine],
                color=color, lw=1.5, marker="o", ms=3, label=f"{Path(name).name}: task goals")
        cur = [r for r in mine if r.get("curriculum")]
        if cur:
            ax.plot([r["step"] for r in cur],
                    [r["curriculum"]["goals_per_episode"] for r in cur], color=color, lw=1,
                    ls="--", label=f"{Path(name).name}: curriculum goals")
        taught = [r for r in mine if r.get("teacher")]
        if taught:
            ax.plot([r["step"] for r in taught],
                    [r["teacher"]["goals_per_episode"] for r in taught], color=color, lw=1,
                    ls=":", label=f"{Path(name).name}: from the teacher's states")
    ax.set_xlabel("training samples")
    ax.set_ylabel("goals per episode (deterministic)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, Path(path))
