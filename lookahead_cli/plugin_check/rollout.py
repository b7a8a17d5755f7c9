"""The main rollout of ``check sim``: random actions, every transition checked against
the task (reward, success, terminated, final_state, goals, episode statistics)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ..contracts import StepResult, VectorEnv
from .report import CheckReport, Raised, call_plugin
from .settings import SimCheckOptions

#: Checks after the environment is built, in order (skipped when it cannot be).
LATER = ("reset", "observe", "step_shapes", "finite", "reward", "success", "terminated",
         "truncated", "final_state", "goal_changes", "episode_stats", "determinism",
         "dataset")


def skip_rest(report: CheckReport, why: str) -> None:
    """Record every check of :data:`LATER` not yet run as skipped, ``why``."""
    done = {r.name for r in report.results}
    for name in LATER:
        if name not in done:
            report.add(name, "skip", why)


def _t(x: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(x))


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


class Rollout:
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
            skip_rest(report, "reset() failed")
            return
        problems = (_shape_problems("reset() state", state, (n, state_size), np.float32)
                    + _shape_problems("reset() goal", goal, (n, goal_size), np.float32))
        if not problems and not (np.isfinite(state).all() and np.isfinite(goal).all()):
            problems.append("reset() returned non-finite values")
        if problems:
            report.add("reset", "fail", "; ".join(problems))
            skip_rest(report, "reset() returned wrong arrays")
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
        if not isinstance(res, StepResult):
            f["step_shapes"].fail(f"step {t}: step() returned {type(res).__name__}, not a "
                                  "StepResult")
            return False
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
