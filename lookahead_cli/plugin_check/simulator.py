"""``lookahead check sim``: what a simulator must do beyond returning arrays of the right
shape.

The project's counterpart of gymnasium's ``check_env``. :func:`check_simulator` builds a
simulator plugin's task and environments and checks, on real transitions through
successes, terminations and time-outs, that:

* shapes, dtypes and finiteness of everything ``reset`` and ``step`` return hold;
* the task's layout obeys the reserved names (:mod:`lookahead_cli.layouts`) and the
  environment's task has the layout ``make_task`` gives;
* ``reward`` equals ``task.reward(state, action, final_state, goal)``, ``success``
  equals ``task.success``, ``terminated`` equals ``task.fallen``;
* ``info["final_state"]`` is the true last state of an ending episode (not the state
  after the reset), goals change only on a success or a reset, and the per-episode
  statistics add up;
* the same seed gives the same trajectories, in two environments and after a reset;
* a dataset collected the way ``collect`` does records the task's full layout;
* its ``shortcuts`` (the flags it adds to the commands) name fields a flag can set.

:mod:`.models` checks dynamics models, policies and planners with the same report;
:mod:`.layers` resolves each check's config from the command's layers.

Each check gives a :class:`CheckResult`; an exception raised by the plugin fails the
check that called it (with the exception kept for ``--debug``) and skips the checks that
needed its result.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel

from ..checks import label_of
from ..contracts import StateLayout, Task, VectorEnv
from ..errors import UserError
from ..layouts import RESERVED, FullLayout, check_reserved, differences
from ..registry import shortcut_problems
from .report import CheckReport, Raised, call_plugin
from .rollout import Rollout, skip_rest
from .settings import SimCheckOptions


def check_simulator(factory: Any, options: BaseModel, settings: SimCheckOptions | None = None,
                    label: str | None = None, name: str = "checked") -> CheckReport:
    """Run every simulator check on ``factory`` with ``options``.

    Args:
        factory: a :class:`~lookahead_cli.contracts.SimulatorPlugin` instance.
        options: its validated options.
        settings: how long and how wide to check (default :class:`SimCheckOptions`).
        label: how failures name the plugin (default: the registry's label).
        name: the simulator's entry-point name (recorded in the check's dataset).

    Returns:
        the report; ``report.ok`` is ``False`` when a check failed.
    """
    s = settings or SimCheckOptions()
    report = CheckReport(label or label_of(factory), "simulator")
    _check_shortcuts(report, factory)
    try:
        task = _check_task(report, factory, options)
        env = call_plugin(report, "make_env", "make_env()", factory.make_env, options,
                          s.num_envs, s.seed)
    except Raised:
        skip_rest(report, "the simulator could not be built")
        return report
    try:
        if not _check_env_attributes(report, env, task, s.num_envs):
            skip_rest(report, "the environment's attributes are wrong")
            return report
        Rollout(report, env, s).run()
    finally:
        try:
            env.close()
        except Exception as exc:  # noqa: BLE001
            report.add("close", "fail", f"close() raised {type(exc).__name__}: {exc}", exc)
    _check_determinism(report, factory, options, s)
    _check_dataset(report, factory, options, task, s, name)
    return report


def _check_shortcuts(report: CheckReport, factory: Any) -> None:
    problems = shortcut_problems(type(factory))
    if problems:
        report.add("shortcuts", "fail", "; ".join(problems) + " (the commands leave its "
                   "shortcut flags out)")
        return
    declared = type(factory).shortcuts
    report.add("shortcuts", "pass", "flags " + ", ".join(
        "--" + n.replace("_", "-") for n in declared) if declared else "no shortcut flags")


#: Checks after the environment is built, in order (skipped when it cannot be).
def _check_task(report: CheckReport, factory: Any, options: BaseModel) -> Task:
    task = call_plugin(report, "task", "make_task()", factory.make_task, options)
    if not isinstance(task, Task):
        report.add("task", "fail", f"make_task() returned {type(task).__name__}, not a Task")
        raise Raised
    problems = []
    if not isinstance(task.layout, StateLayout):
        problems.append(f"layout is {type(task.layout).__name__}, not a StateLayout")
    try:
        sizes = {"action_size": task.action_size, "goal_size": task.goal_size,
                 "obs_size": task.obs_size}
    except AttributeError as exc:
        sizes = {}
        problems.append(f"the task lacks a declared attribute: {exc}")
    for name, value in sizes.items():
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            problems.append(f"{name} is {value!r}, not an int >= 0")
    if problems:
        report.add("task", "fail", "; ".join(problems))
        raise Raised
    report.add("task", "pass", f"{FullLayout.of_task(task).describe()}; obs {task.obs_size}")
    try:
        check_reserved(task.layout, task.action_size, "its task")
    except UserError as exc:
        report.add("reserved_names", "fail", str(exc))
        raise Raised from exc
    used = [n for n in task.layout.names if n in RESERVED]
    report.add("reserved_names", "pass",
               f"reserved: {', '.join(used)}" if used else "no reserved names used")
    return task


def _check_env_attributes(report: CheckReport, env: Any, task: Task, n: int) -> bool:
    problems = []
    if not isinstance(env, VectorEnv):
        report.add("env", "fail", f"make_env() returned {type(env).__name__}, not a VectorEnv")
        return False
    if env.num_envs != n:
        problems.append(f"num_envs is {env.num_envs}, asked for {n}")
    if not isinstance(env.max_episode_steps, int) or env.max_episode_steps <= 0:
        problems.append(f"max_episode_steps is {env.max_episode_steps!r}")
    if not isinstance(env.control_dt, (int, float)) or not env.control_dt > 0:
        problems.append(f"control_dt is {env.control_dt!r}")
    if not isinstance(env.task, Task):
        problems.append(f"task is {type(env.task).__name__}, not a Task")
    else:
        diff = differences(FullLayout.of_task(task), FullLayout.of_task(env.task))
        if diff:
            problems.append(f"the environment's task differs from make_task()'s in "
                            f"{' and '.join(diff)}: {FullLayout.of_task(env.task).describe()} "
                            f"vs {FullLayout.of_task(task).describe()}")
    if problems:
        report.add("env", "fail", "; ".join(problems))
        return False
    report.add("env", "pass", f"{n} copies, time limit {env.max_episode_steps} steps, "
               f"control_dt {env.control_dt:g} s; task matches make_task()")
    return True


def _rollout_arrays(factory: Any, options: BaseModel, s: SimCheckOptions,
                    reset_twice: bool) -> list[np.ndarray]:
    env = factory.make_env(options, s.num_envs, s.seed)
    try:
        out: list[np.ndarray] = []
        if reset_twice:
            state, goal = env.reset(seed=s.seed)
            out += [np.array(state), np.array(goal)]
            for _ in range(3):  # move on, then reset with the seed again
                env.step(np.zeros((s.num_envs, env.task.action_size), np.float32))
        state, goal = env.reset(seed=s.seed)
        out += [np.array(state), np.array(goal)]
        rng = np.random.default_rng(s.seed + 1)
        for _ in range(s.determinism_steps):
            a = rng.uniform(-1.0, 1.0, (s.num_envs, env.task.action_size)).astype(np.float32)
            res = env.step(a)
            out += [np.array(res.state), np.array(res.goal), np.array(res.reward),
                    np.array(res.terminated), np.array(res.truncated)]
        return out
    finally:
        env.close()


def _check_determinism(report: CheckReport, factory: Any, options: BaseModel,
                       s: SimCheckOptions) -> None:
    if any(r.name in ("reset", "step", "step_shapes") and r.status != "pass"
           for r in report.results):
        report.add("determinism", "skip", "reset or step failed")
        return
    try:
        a = call_plugin(report, "determinism", "a same-seed rollout", _rollout_arrays, factory,
                  options, s, False)
        b = call_plugin(report, "determinism", "a same-seed rollout", _rollout_arrays, factory,
                  options, s, True)
    except Raised:
        return
    what = ("state", "goal", "reward", "terminated", "truncated")
    # the second environment reset with the seed, stepped, then reset with it again
    for pairs, how in ((zip(a[:2], b[:2]), f"two fresh environments reset with seed {s.seed}"),
                       (zip(a, b[2:]), f"a second reset(seed={s.seed}) of one environment "
                        "and a fresh environment")):
        for k, (x, y) in enumerate(pairs):
            if np.array_equal(x, y):
                continue
            where = "reset()" if k < 2 else f"step {(k - 2) // 5}"
            name = ("state", "goal")[k] if k < 2 else what[(k - 2) % 5]
            diff = (f", largest difference {np.abs(x.astype(np.float64) - y).max():.3g}"
                    if x.dtype != np.bool_ and x.shape == y.shape else "")
            report.add("determinism", "fail", f"{how} gave different {name} at "
                       f"{where}{diff}")
            return
    report.add("determinism", "pass", f"two environments with seed {s.seed}: identical "
               f"resets and {s.determinism_steps} steps; a second reset(seed) repeats the first")


def _check_dataset(report: CheckReport, factory: Any, options: BaseModel, task: Task,
                   s: SimCheckOptions, name: str) -> None:
    """A few transitions collected the way ``collect`` does (through the core's boundary
    wrapper and dataset writer), read back: the dataset records the task's full layout."""
    from ..data.collector import ShardJob, run_shard
    from ..data.reader import TransitionDataset

    if any(r.name in ("reset", "step", "step_shapes") and r.status != "pass"
           for r in report.results):
        report.add("dataset", "skip", "reset or step failed")
        return
    with tempfile.TemporaryDirectory(prefix="lookahead-check-") as tmp:
        path = Path(tmp) / "check.h5"
        job = ShardJob(index=0, sim_target="", sim_name=name,
                       sim_options=options.model_dump(mode="json"), num_envs=s.num_envs,
                       seed=s.seed, transitions=4 * s.num_envs, path=str(path),
                       attrs={"simulator": name}, sim_label=report.plugin)
        try:
            call_plugin(report, "dataset", "collecting", run_shard, job, factory=factory)
        except Raised:
            return
        with TransitionDataset(path) as ds:
            recorded, rows = FullLayout.from_attrs(ds.attrs), ds.num_transitions
    diff = differences(FullLayout.of_task(task, name), recorded)
    if diff:
        report.add("dataset", "fail", f"the dataset records another layout than the task's "
                   f"({' and '.join(diff)}): {recorded.describe()}")
    else:
        report.add("dataset", "pass", f"{rows} transitions collected and read back with the "
                   f"task's layout: {recorded.describe()}")
