"""``lookahead check``: what a plugin must do beyond returning arrays of the right shape.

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
* a dataset collected the way ``collect`` does records the task's full layout.

:mod:`lookahead_cli.plugin_check_models` checks dynamics models, policies and planners
with the same report.

Each check gives a :class:`CheckResult`; an exception raised by the plugin fails the
check that called it (with the exception kept for ``--debug``) and skips the checks that
needed its result.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from pydantic import BaseModel, Field

from .checks import label_of
from .config import CommandConfig, Options, SimulatorChoice
from .contracts import StateLayout, StepResult, Task, VectorEnv
from .errors import UserError
from .layouts import RESERVED, FullLayout, check_reserved, differences
from .stages.base import Layers

Status = Literal["pass", "fail", "skip"]


class SimCheckOptions(Options):
    """Settings of :func:`check_simulator`."""

    num_envs: int = Field(4, ge=1, le=256, description="Environment copies stepped.")
    steps: int | None = Field(None, ge=1, description="Control steps of the main rollout "
                              "(None: the time limit plus 2, so that episodes can time out; "
                              "at most max_steps).")
    max_steps: int = Field(2000, ge=1, description="Upper bound of the default steps.")
    determinism_steps: int = Field(40, ge=1, description="Steps of each of the two "
                                   "same-seed rollouts that are compared.")
    seed: int = Field(0, description="Seed of the environments and of the random actions.")
    atol: float = Field(1e-4, gt=0, description="Absolute tolerance of reward and "
                        "episode-return comparisons (float32 sums).")
    rtol: float = Field(1e-4, ge=0, description="Relative tolerance of the same.")


@dataclass
class CheckResult:
    """One check.

    Attributes:
        name: the check's name (``reward``, ``determinism``, ...).
        status: ``pass``, ``fail`` or ``skip``.
        detail: what was found (the first failure, or what was covered).
        error: the plugin's exception when the check failed by one.
    """

    name: str
    status: Status
    detail: str = ""
    error: BaseException | None = None


@dataclass
class CheckReport:
    """Every check of one plugin.

    Attributes:
        plugin: how the plugin is named (entry point and distribution).
        kind: ``simulator`` or ``dynamics``.
        results: the checks, in the order they ran.
        coverage: what the rollout went through (steps, successes, terminations, ...).
    """

    plugin: str
    kind: str
    results: list[CheckResult] = field(default_factory=list)
    coverage: dict[str, int] = field(default_factory=dict)

    @property
    def failures(self) -> list[CheckResult]:
        return [r for r in self.results if r.status == "fail"]

    @property
    def ok(self) -> bool:
        return not self.failures

    def add(self, name: str, status: Status, detail: str = "",
            error: BaseException | None = None) -> CheckResult:
        result = CheckResult(name, status, " ".join(detail.split()), error)
        self.results.append(result)
        return result

    def to_dict(self) -> dict[str, Any]:
        return {"plugin": self.plugin, "kind": self.kind, "ok": self.ok,
                "coverage": dict(self.coverage),
                "checks": [{"name": r.name, "status": r.status, "detail": r.detail}
                           for r in self.results]}

    def lines(self) -> list[str]:
        """One line per failed check, naming the check and the plugin."""
        return [f"check {r.name} failed for {self.plugin}: {r.detail}" for r in self.failures]


class Raised(Exception):
    """A plugin call raised; the check is already recorded as failed (by
    :func:`call_plugin`)."""


def call_plugin(report: CheckReport, check: str, what: str, fn: Any, *args: Any,
                **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``; an exception fails ``check`` (``what`` raised ...) and
    becomes :class:`Raised`."""
    try:
        return fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - a plugin fault is a failed check
        report.add(check, "fail", f"{what} raised {type(exc).__name__}: {exc}", exc)
        raise Raised from exc


def _t(x: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(x))


# --------------------------------------------------------------------------- simulator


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
    try:
        task = _check_task(report, factory, options)
        env = call_plugin(report, "make_env", "make_env()", factory.make_env, options,
                          s.num_envs, s.seed)
    except Raised:
        _skip_rest(report, "the simulator could not be built")
        return report
    try:
        if not _check_env_attributes(report, env, task, s.num_envs):
            _skip_rest(report, "the environment's attributes are wrong")
            return report
        _Rollout(report, env, s).run()
    finally:
        try:
            env.close()
        except Exception as exc:  # noqa: BLE001
            report.add("close", "fail", f"close() raised {type(exc).__name__}: {exc}", exc)
    _check_determinism(report, factory, options, s)
    _check_dataset(report, factory, options, task, s, name)
    return report


#: Checks after the environment is built, in order (skipped when it cannot be).
_LATER = ("reset", "observe", "step_shapes", "finite", "reward", "success", "terminated",
          "truncated", "final_state", "goal_changes", "episode_stats", "determinism",
          "dataset")


def _skip_rest(report: CheckReport, why: str) -> None:
    done = {r.name for r in report.results}
    for name in _LATER:
        if name not in done:
            report.add(name, "skip", why)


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


def _shape_problems(what: str, value: Any, shape: tuple[int, ...], dtype: Any) -> list[str]:
    if not isinstance(value, np.ndarray):
        return [f"{what} is {type(value).__name__}, not a numpy array"]
    out = []
    if value.shape != shape:
        out.append(f"{what} has shape {list(value.shape)}, expected {list(shape)}")
    if value.dtype != np.dtype(dtype):
        out.append(f"{what} has dtype {value.dtype}, expected {np.dtype(dtype)}")
    return out


class _First:
    """The first failure of a per-step check (later ones are counted)."""

    def __init__(self) -> None:
        self.detail: str | None = None
        self.count = 0
        self.error: BaseException | None = None

    def fail(self, detail: str, error: BaseException | None = None) -> None:
        self.count += 1
        if self.detail is None:
            self.detail, self.error = detail, error

    def result(self, report: CheckReport, name: str, passed: str) -> None:
        if self.detail is None:
            report.add(name, "pass", passed)
        else:
            more = f" ({self.count} failing steps)" if self.count > 1 else ""
            report.add(name, "fail", self.detail + more, self.error)


class _Rollout:
    """The main rollout: random actions, every transition checked against the task."""

    NAMES = ("step_shapes", "finite", "reward", "success", "terminated", "final_state",
             "goal_changes", "episode_stats")

    def __init__(self, report: CheckReport, env: VectorEnv, s: SimCheckOptions) -> None:
        self.report, self.env, self.s = report, env, s
        self.task = env.task
        self.n = env.num_envs
        self.first = {name: _First() for name in self.NAMES}
        self.length = np.zeros(self.n, np.int64)
        self.ret = np.zeros(self.n, np.float64)
        self.succ = np.zeros(self.n, np.int64)
        self.cover = {"steps": 0, "transitions": 0, "successes": 0, "terminated": 0,
                      "truncated": 0}
        self.over_limit = 0
        self.truncated_wrong: str | None = None

    def run(self) -> None:
        report, env, task, n, s = self.report, self.env, self.task, self.n, self.s
        state_size, goal_size = task.layout.size, task.goal_size
        try:
            state, goal = call_plugin(report, "reset", "reset()", env.reset, seed=s.seed)
        except Raised:
            _skip_rest(report, "reset() failed")
            return
        problems = (_shape_problems("reset() state", state, (n, state_size), np.float32)
                    + _shape_problems("reset() goal", goal, (n, goal_size), np.float32))
        if not problems and not (np.isfinite(state).all() and np.isfinite(goal).all()):
            problems.append("reset() returned non-finite values")
        if problems:
            report.add("reset", "fail", "; ".join(problems))
            _skip_rest(report, "reset() returned wrong arrays")
            return
        report.add("reset", "pass", f"state [{n}, {state_size}], goal [{n}, {goal_size}]")
        try:
            obs = call_plugin(report, "observe", "task.observe()", task.observe, _t(state),
                              _t(goal))
            shape = tuple(obs.shape) if isinstance(obs, torch.Tensor) else ()
            if shape != (n, task.obs_size) or not torch.isfinite(obs).all():
                report.add("observe", "fail", f"task.observe() gave shape {list(shape)} "
                           f"(expected {[n, task.obs_size]}) or non-finite values")
            else:
                report.add("observe", "pass", f"obs [{n}, {task.obs_size}]")
        except Raised:
            pass
        rng = np.random.default_rng(s.seed)
        steps = s.steps or min(env.max_episode_steps + 2, s.max_steps)
        # even copies act at random every step; odd ones hold one random action per
        # episode, which drives most systems to their limits (terminations)
        steady = np.arange(n) % 2 == 1
        held = rng.uniform(-1.0, 1.0, (n, task.action_size)).astype(np.float32)
        for t in range(steps):
            action = rng.uniform(-1.0, 1.0, (n, task.action_size)).astype(np.float32)
            action[steady] = held[steady]
            try:
                res = call_plugin(report, "step", f"step() at step {t}", env.step, action)
            except Raised:
                break
            if not self._step(t, state, goal, action, res):
                break
            ended = res.terminated | res.truncated
            held[ended] = rng.uniform(-1.0, 1.0, (int(ended.sum()), task.action_size))
            state, goal = res.state, res.goal
        self._results(steps)

    def _step(self, t: int, state: np.ndarray, goal: np.ndarray, action: np.ndarray,
              res: StepResult) -> bool:
        task, n, f = self.task, self.n, self.first
        S, G = task.layout.size, task.goal_size
        info = res.info if isinstance(res.info, dict) else {}
        problems = (_shape_problems("state", res.state, (n, S), np.float32)
                    + _shape_problems("goal", res.goal, (n, G), np.float32)
                    + _shape_problems("reward", res.reward, (n,), np.float32)
                    + _shape_problems("terminated", res.terminated, (n,), np.bool_)
                    + _shape_problems("truncated", res.truncated, (n,), np.bool_)
                    + _shape_problems('info["final_state"]', info.get("final_state"),
                                      (n, S), np.float32)
                    + _shape_problems('info["success"]', info.get("success"), (n,), np.bool_))
        for key in ("episode_return", "episode_length", "episode_successes"):
            problems += _shape_problems(f'info["{key}"]', info.get(key), (n,), np.float32)
        if problems:
            f["step_shapes"].fail(f"step {t}: " + "; ".join(problems))
            return False  # the other checks need the arrays
        done = res.terminated | res.truncated
        final = res.info["final_state"]
        nxt = np.where(done[:, None], final, res.state)
        self.cover["steps"] += 1
        self.cover["transitions"] += n
        self.cover["terminated"] += int(res.terminated.sum())
        self.cover["truncated"] += int(res.truncated.sum())
        self.cover["successes"] += int(res.info["success"].sum())
        if not (np.isfinite(res.state).all() and np.isfinite(res.goal).all()
                and np.isfinite(res.reward).all() and np.isfinite(nxt).all()):
            f["finite"].fail(f"step {t}: non-finite state, goal, reward or final_state")
            return False
        try:
            with torch.no_grad():
                want = self._task("reward", "task.reward()", task.reward, _t(state),
                                  _t(action), _t(nxt), _t(goal)).double().numpy()
                success = self._task("success", "task.success()", task.success, _t(nxt),
                                     _t(goal)).numpy().astype(bool)
                fallen = self._task("terminated", "task.fallen()", task.fallen,
                                    _t(nxt)).numpy().astype(bool)
        except Raised:
            return False
        got = res.reward.astype(np.float64)
        bad = ~np.isclose(got, want, atol=self.s.atol, rtol=self.s.rtol)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            f["reward"].fail(f"step {t}, copy {i}: step() reward {got[i]:.6g} but "
                             f"task.reward(state, action, final_state, goal) = {want[i]:.6g}"
                             f"{' (the episode ended here)' if done[i] else ''}")
        if (res.info["success"] != success).any():
            i = int(np.flatnonzero(res.info["success"] != success)[0])
            f["success"].fail(f"step {t}, copy {i}: info['success'] is "
                              f"{bool(res.info['success'][i])} but task.success(final_state, "
                              f"goal) is {bool(success[i])}")
        if (res.terminated != fallen).any():
            i = int(np.flatnonzero(res.terminated != fallen)[0])
            f["terminated"].fail(f"step {t}, copy {i}: terminated is "
                                 f"{bool(res.terminated[i])} but task.fallen(final_state) is "
                                 f"{bool(fallen[i])}")
        if done.any() and np.array_equal(final[done], res.state[done]):
            f["final_state"].fail(f"step {t}: info['final_state'] of the {int(done.sum())} "
                                  "ending episode(s) equals the state after the reset; it "
                                  "must be the last state of the old episode")
        keep = ~done & ~res.info["success"]
        if keep.any() and not np.array_equal(res.goal[keep], goal[keep]):
            i = int(np.flatnonzero(keep & (res.goal != goal).any(1))[0])
            f["goal_changes"].fail(f"step {t}, copy {i}: the goal changed without a success "
                                   "or a reset")
        self.length += 1
        self.ret += got
        self.succ += res.info["success"].astype(np.int64)
        self._episode_stats(t, res, done)
        limit = self.env.max_episode_steps
        if (res.truncated & (self.length != limit)).any() and self.truncated_wrong is None:
            i = int(np.flatnonzero(res.truncated & (self.length != limit))[0])
            self.truncated_wrong = (f"step {t}, copy {i}: truncated after "
                                    f"{self.length[i]} steps, the time limit is {limit}")
        self.over_limit += int((~done & (self.length >= limit)).sum())
        self.length[done] = 0
        self.ret[done] = 0.0
        self.succ[done] = 0
        return True

    def _task(self, check: str, what: str, fn: Any, *args: Any) -> Any:
        """A task function's result; its exception fails ``check``."""
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - a plugin fault is a failed check
            self.first[check].fail(f"{what} raised {type(exc).__name__}: {exc}", exc)
            raise Raised from exc

    def _episode_stats(self, t: int, res: StepResult, done: np.ndarray) -> None:
        info, f = res.info, self.first["episode_stats"]
        stats = {"episode_return": self.ret, "episode_length": self.length,
                 "episode_successes": self.succ}
        for key, mine in stats.items():
            got = info[key]
            if not np.isnan(got[~done]).all():
                f.fail(f"step {t}: info['{key}'] is not NaN where no episode ended")
                return
            if done.any():
                close = np.isclose(got[done].astype(np.float64), mine[done],
                                   atol=self.s.atol * max(1, int(self.length.max())),
                                   rtol=1e-3)
                if not close.all():
                    i = int(np.flatnonzero(done)[int(np.flatnonzero(~close)[0])])
                    f.fail(f"step {t}, copy {i}: info['{key}'] is {got[i]:.6g} but the "
                           f"episode's own count is {mine[i]:.6g}")
                    return

    def _results(self, steps: int) -> None:
        report, c = self.report, self.cover
        report.coverage.update(c)
        through = (f"{c['steps']} steps of {self.n} copies: {c['successes']} successes, "
                   f"{c['terminated']} terminations, {c['truncated']} time-outs")
        f = self.first
        f["step_shapes"].result(report, "step_shapes", "state, goal, reward, terminated, "
                                "truncated and info arrays of the right shapes and dtypes")
        f["finite"].result(report, "finite", "every value finite")
        f["reward"].result(report, "reward", f"equals task.reward on {through}")
        f["success"].result(report, "success", "info['success'] equals task.success"
                            if c["successes"] else "equals task.success (no success seen)")
        f["terminated"].result(report, "terminated", "equals task.fallen(final_state)")
        if self.truncated_wrong:
            report.add("truncated", "fail", self.truncated_wrong)
        elif self.over_limit:
            report.add("truncated", "fail", f"{self.over_limit} episode step(s) went past "
                       f"the time limit of {self.env.max_episode_steps} without truncated")
        elif c["truncated"]:
            report.add("truncated", "pass", f"{c['truncated']} time-outs, each at "
                       f"{self.env.max_episode_steps} steps")
        else:
            report.add("truncated", "skip", f"no episode reached the time limit of "
                       f"{self.env.max_episode_steps} steps in {c['steps']} steps")
        if f["final_state"].detail is None and not (c["terminated"] or c["truncated"]):
            report.add("final_state", "skip", "no episode ended")
        else:
            f["final_state"].result(report, "final_state", "the last state of each ending "
                                    "episode (rewards and task checks agree on it)")
        f["goal_changes"].result(report, "goal_changes", "goals change only on a success "
                                 "or a reset")
        f["episode_stats"].result(report, "episode_stats", "episode return, length and "
                                  "successes add up; NaN elsewhere")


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
    from .data.collector import ShardJob, run_shard
    from .data.reader import TransitionDataset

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


# --------------------------------------------------------------------------- from layers


class CheckSimConfig(CommandConfig, SimCheckOptions):
    """Config of ``check sim``: the simulator and its options, and how to check it."""

    sim: SimulatorChoice = Field(default_factory=SimulatorChoice,
                                 description="The simulator plugin to check, with its options.")


def check_sim_layers(layers: Layers) -> CheckReport:
    """Resolve :class:`CheckSimConfig` from ``layers`` and check its simulator.

    Raises:
        UserError: a config, plugin name or option that fails.
    """
    resolved = layers.resolve(CheckSimConfig)
    entry, factory, options = resolved.plugins["sim"]
    return check_simulator(factory, options, resolved.config, entry.label, entry.name)
