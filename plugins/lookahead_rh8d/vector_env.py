"""The vectorized environment: ``num_envs`` hands over worker processes.

Environments are split into contiguous blocks, one block per worker; each worker builds
its block's copies with the backend's :class:`~lookahead_rh8d.episodes.PhysicsBuilder`
(PyBullet clients, MuJoCo data) and answers one message per step for its whole block
(actions in, every result array out). With one worker the block runs in the calling
process, with no pipe at all. Both hand backends use this one class.

Semantics (``lookahead_cli.contracts``): same-step autoreset; ``info`` holds
``final_state`` (the true next state of every row: the last state of the old episode
where one ended), ``success`` and, where an episode ended, ``episode_return``,
``episode_length`` and ``episode_successes`` (NaN elsewhere).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
import traceback
import weakref
from typing import Any

import numpy as np
from pydantic import ValidationError

from lookahead_cli.config import format_validation_error
from lookahead_cli.contracts import StepResult, VectorEnv
from lookahead_cli.errors import UserError
from lookahead_cli.task.curriculum import GoalCurriculum, GoalCurriculumOptions, GoalLevel
from lookahead_cli.task.demo_starts import DemoStartOptions, StartSchedule, TeacherStarts

from .actuation import build_task, spawn_point
from .episodes import RESHAPEABLE, EnvBatch, PhysicsBuilder
from .restarts import StateArchive

_INFO_KEYS = ("final_state", "success", "episode_return", "episode_length",
              "episode_successes")


def _spin_until_ready(conn: Any, seconds: float) -> None:
    """Poll ``conn`` for up to ``seconds``, yielding the CPU between polls."""
    deadline = time.perf_counter() + seconds
    while not conn.poll(0) and time.perf_counter() < deadline:
        os.sched_yield()


def _worker(conn: Any, builder: PhysicsBuilder, env_ids: list[int]) -> None:
    """Worker loop: build the block, then answer (command, argument) messages."""
    import torch

    torch.set_num_threads(1)
    batch = None
    try:
        options = builder.options
        batch = EnvBatch(options, builder(len(env_ids)), env_ids)
        conn.send(("ok", batch.info()))
        spin = options.worker_spin_ms / 1e3
        while True:
            if spin > 0:
                _spin_until_ready(conn, spin)
            cmd, arg = conn.recv()
            if cmd == "step":
                conn.send(("ok", batch.step(arg)))
            elif cmd == "step_rows":
                conn.send(("ok", batch.step(arg[1], arg[0])))
            elif cmd == "reset":
                conn.send(("ok", batch.reset(arg)))
            elif cmd == "goal_level":
                batch.set_goal_level(None if arg is None else GoalLevel.from_json(arg))
                conn.send(("ok", None))
            elif cmd == "restart_pool":
                batch.set_restart_pool(*arg)
                conn.send(("ok", None))
            elif cmd == "start_states":
                batch.set_start_states(*arg)
                conn.send(("ok", None))
            elif cmd == "render":
                conn.send(("ok", batch.render(*arg)))
            elif cmd == "close":
                break
            else:
                conn.send(("error", f"unknown command {cmd!r}"))
    except (EOFError, KeyboardInterrupt):
        pass
    except Exception:  # report to the parent rather than die silently
        try:
            conn.send(("error", traceback.format_exc()))
        except (BrokenPipeError, OSError):
            pass
    finally:
        if batch is not None:
            batch.close()
        conn.close()


class _Remote:
    """A worker process and its end of the pipe."""

    def __init__(self, ctx: Any, builder: PhysicsBuilder, env_ids: list[int],
                 label: str) -> None:
        self.label = label
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(
            target=_worker, args=(child, builder, env_ids),
            daemon=True, name=f"lookahead-{label.lower()}-{env_ids[0]}",
        )
        self.proc.start()
        child.close()

    def send(self, cmd: str, arg: Any = None) -> None:
        self.conn.send((cmd, arg))

    def recv(self) -> Any:
        try:
            status, value = self.conn.recv()
        except EOFError:
            raise RuntimeError(
                f"{self.label} worker {self.proc.name} died (exit code {self.proc.exitcode})"
            ) from None
        if status != "ok":
            raise RuntimeError(f"{self.label} worker {self.proc.name} failed:\n{value}")
        return value


def _shutdown(remotes: list[_Remote]) -> None:
    for r in remotes:
        try:
            r.send("close")
        except (BrokenPipeError, OSError):
            pass
    for r in remotes:
        r.proc.join(timeout=5)
        if r.proc.is_alive():
            r.proc.terminate()
            r.proc.join(timeout=5)
        r.conn.close()


def _merge(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The workers' step arrays, concatenated in worker order."""
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _result(out: dict[str, np.ndarray]) -> StepResult:
    info = {k: out[k] for k in _INFO_KEYS}
    return StepResult(out["state"], out["goal"], out["reward"], out["terminated"],
                      out["truncated"], info)


class HandVectorEnv(VectorEnv):
    """``num_envs`` copies of the in-hand task over ``options.num_workers`` processes.

    Args:
        builder: builds a block of copies in a backend (holds the options).
        num_envs: number of environments.
        seed: seed of the first :meth:`reset` when it is called without one.
        label: the backend's name in worker names and errors (``PyBullet``, ``MuJoCo``).
    """

    def __init__(self, builder: PhysicsBuilder, num_envs: int, seed: int,
                 label: str) -> None:
        if num_envs < 1:
            raise ValueError("num_envs must be at least 1")
        options = builder.options
        self.options = options
        self.num_envs = int(num_envs)
        self.task = build_task(options)
        self.max_episode_steps = options.task.max_episode_steps
        self.control_dt = options.control_dt
        self._seed = int(seed)
        self._seeded = False
        workers = min(options.num_workers, self.num_envs)
        blocks = np.array_split(np.arange(self.num_envs), workers)
        self._blocks = [b.tolist() for b in blocks]
        self._local: EnvBatch | None = None
        self._remotes: list[_Remote] = []
        self._closed = False
        # row groups: global rows, and each worker's local rows, per group (row_groups)
        self._groups: list[np.ndarray] = []
        self._group_local: list[list[np.ndarray]] = []
        self._set_groups(1)
        self._in_flight: list[int] = []  # groups started and not yet waited, in order
        self._pending_local: tuple[int, np.ndarray] | None = None
        if workers == 1:
            self._local = EnvBatch(options, builder(len(self._blocks[0])), self._blocks[0])
        else:
            ctx = mp.get_context(options.start_method)
            self._remotes = [_Remote(ctx, builder, b, label) for b in self._blocks]
            self._finalizer = weakref.finalize(self, _shutdown, self._remotes)
            try:
                for r in self._remotes:
                    r.recv()
            except Exception:
                self.close()
                raise
        self.action_size = self.task.action_size
        self.curriculum: GoalCurriculum | None = None
        self._level_changed = False
        #: held, tilted states a share of training episodes start from (curriculum.restarts)
        self.archive: StateArchive | None = None
        self._rows_since_pool = 0
        #: a teacher's states a share of training episodes start from (demo_starts)
        self._teacher: TeacherStarts | None = None
        self._start_share = 0.0
        self._start_steps: int | None = None
        self.start_schedule: StartSchedule | None = None
        self._starts_changed = False

    # ------------------------------------------------------------------ curriculum

    def _push_goal_level(self) -> None:
        level = None if self.curriculum is None else self.curriculum.level
        if self._local is not None:
            self._local.set_goal_level(level)
        elif self._remotes:
            self._gather("goal_level", [None if level is None else level.to_json()]
                         * len(self._remotes))

    def _record_goals(self, out: dict[str, np.ndarray]) -> None:
        """Feed the step's goal outcomes to the curriculum; a new level reaches every
        copy before the next step, so levels do not depend on the number of workers.
        With restarts, offer the step's true next states to the archive (not those of
        episodes that ended in a fall)."""
        if self.start_schedule is not None:
            outcome = out["teacher_goal"]
            if self.start_schedule.record(int((outcome > 0).sum()), int((outcome < 0).sum())):
                self._starts_changed = True
        if self.curriculum is None:
            return
        success, done = out["success"], out["terminated"] | out["truncated"]
        ours = out["on_level"]  # goals of episodes under the level's simulator options
        if self.curriculum.record(int((success & ours).sum()),
                                  int((done & ~success & ours).sum())):
            self._level_changed = True
        if self.archive is not None:
            self.archive.offer(out["final_state"], ~out["terminated"])
            self._rows_since_pool += len(success)

    def _send_restart_pools(self, force: bool = False) -> None:
        """Hand every worker a fresh draw of archived states to start episodes from,
        every ``refresh_every`` steps' worth of rows, once no step is in flight."""
        if self.archive is None or self._in_flight:
            return
        o = self.archive.options
        if not force and self._rows_since_pool < o.refresh_every * self.num_envs:
            return
        self._rows_since_pool = 0
        if self._local is not None:
            self._local.set_restart_pool(self.archive.draw(o.pool), o.share)
        elif self._remotes:
            self._gather("restart_pool", [(self.archive.draw(o.pool), o.share)
                                          for _ in self._remotes])

    def _send_goal_level(self) -> None:
        """Send a changed level (and a widened window of teacher starts) once no step is
        in flight (between whole steps)."""
        if self._level_changed and not self._in_flight:
            self._level_changed = False
            self._push_goal_level()
        if self._starts_changed and not self._in_flight:
            self._starts_changed = False
            self._push_start_states()

    def _push_start_states(self) -> None:
        if self._teacher is None or self.start_schedule is None:
            return
        rows = self._teacher.within(self.start_schedule.lookback)
        limits = None if self._start_steps is None else rows.steps_to_goal + self._start_steps
        arg = (rows.state, rows.goal, self._start_share, limits)
        if self._local is not None:
            self._local.set_start_states(*arg)
        elif self._remotes:
            self._gather("start_states", [arg] * len(self._remotes))

    def set_curriculum(self, options: GoalCurriculumOptions) -> None:
        """Draw goals by a curriculum from now on (its first level at once).

        Raises:
            UserError: goals as near as ``min_angle`` would count as reached at once.
        """
        self._check_idle()
        tolerance = self.task.options.success_tolerance
        if options.min_angle <= tolerance:
            raise UserError(f"curriculum.min_angle {options.min_angle} must exceed the "
                            f"task's success_tolerance {tolerance}: a goal that near would "
                            "count as reached when it is drawn")
        if options.start_tolerance is not None and options.start_tolerance <= tolerance:
            raise UserError(f"curriculum.start_tolerance {options.start_tolerance} must "
                            f"exceed the task's success_tolerance {tolerance}")
        self._check_schedule(options)
        self.curriculum = GoalCurriculum(options, tolerance)
        self._level_changed = True
        self._send_goal_level()
        restarts = options.restarts
        self.archive = None
        if restarts.share > 0:
            adduction = (self.options.actuated_joints.index("wrist_adduction")
                         if "wrist_adduction" in self.options.actuated_joints else None)
            self.archive = StateArchive(restarts, self.task.layout, spawn_point(self.options),
                                        adduction, seed=self._seed)
            self._send_restart_pools(force=True)

    def _check_schedule(self, options: GoalCurriculumOptions) -> None:
        """Refuse a schedule of an option this simulator cannot change during a run, or
        a value its options refuse (a rounded egg).

        Raises:
            UserError: either.
        """
        schedule = options.schedule
        if schedule.option is None:
            return
        if schedule.option not in RESHAPEABLE:
            raise UserError(f"curriculum.schedule.option {schedule.option!r}: this "
                            "simulator changes only " + ", ".join(RESHAPEABLE)
                            + " during a run")
        own = self.options.model_dump()
        for value in schedule.values:
            try:
                type(self.options).model_validate({**own, schedule.option: value})
            except ValidationError as exc:
                raise UserError(f"curriculum.schedule: {schedule.option} {value}: "
                                + format_validation_error(exc, prefix="sim.options")
                                ) from None

    def set_start_states(self, starts: TeacherStarts, options: DemoStartOptions) -> None:
        """Start ``options.share`` of later episodes from the teacher's states within the
        schedule's window before their successes, with their goals (``train-policy``'s
        ``demo_starts``); every worker gets the window's rows, again at each widening.

        Raises:
            UserError: rows of another width than this task's states and goals.
        """
        self._check_idle()
        states, goals = starts.state, starts.goal
        if (states.ndim != 2 or states.shape[1] != self.task.layout.size
                or goals.shape != (len(states), self.task.goal_size)):
            raise UserError(f"start states {states.shape} and goals {goals.shape} do not "
                            f"fit this task's {self.task.layout.size}-value states and "
                            f"{self.task.goal_size}-value goals")
        self._teacher, self._start_share = starts, options.share
        self._start_steps = options.episode_steps
        self.start_schedule = StartSchedule(options)
        self._push_start_states()

    def curriculum_state(self) -> dict[str, Any]:
        """The goal curriculum's progress, the restart archive and the teacher starts'
        schedule (each where in use; ``{}`` with none), for checkpoints."""
        state = {} if self.curriculum is None else self.curriculum.state_dict()
        if self.archive is not None:
            state["restart_archive"] = self.archive.state_dict()
        if self.start_schedule is not None:
            state["demo_starts"] = self.start_schedule.state_dict()
        return state

    def load_curriculum_state(self, state: dict[str, Any]) -> None:
        """Continue a curriculum (and the teacher starts' schedule) from
        :meth:`curriculum_state`'s output."""
        if self.start_schedule is not None and state.get("demo_starts"):
            self.start_schedule.load_state_dict(state["demo_starts"])
            self._push_start_states()
        if self.curriculum is None or not state or "stage_index" not in state:
            return
        self.curriculum.load_state_dict(state)
        self._level_changed = True
        self._send_goal_level()
        if self.archive is not None and state.get("restart_archive"):
            self.archive.load_state_dict(state["restart_archive"])
            self._send_restart_pools(force=True)

    def curriculum_metrics(self) -> dict[str, float]:
        """The curriculum's stage, widest goal distance and share of goals reached (and,
        with restarts, the archive's size and tilt; with teacher starts, their window
        and the share of their first goals reached)."""
        out = {} if self.curriculum is None else self.curriculum.metrics()
        if self.archive is not None:
            out.update(self.archive.metrics())
        if self.start_schedule is not None:
            out.update(self.start_schedule.metrics())
        return out

    @property
    def num_workers(self) -> int:
        """Worker processes in use (1: the calling process)."""
        return max(1, len(self._remotes))

    @property
    def worker_pids(self) -> list[int]:
        """Process ids of the workers (empty when the copies run in this process)."""
        return [r.proc.pid for r in self._remotes if r.proc.pid is not None]

    def _gather(self, cmd: str, args: list[Any]) -> list[Any]:
        for r, a in zip(self._remotes, args):
            r.send(cmd, a)
        return [r.recv() for r in self._remotes]

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Reset every environment; the first reset without a seed uses ``make_env``'s."""
        self._check_idle()
        if seed is None and not self._seeded:
            seed = self._seed
        self._seeded = True
        if self._local is not None:
            return self._local.reset(seed)
        parts = self._gather("reset", [seed] * len(self._remotes))
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))

    def step(self, action: np.ndarray) -> StepResult:
        """One control step of every environment (actions clipped to ``[-1, 1]``)."""
        self._check_idle()
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (self.num_envs, self.action_size):
            raise ValueError(
                f"action shape {action.shape} != ({self.num_envs}, {self.action_size})"
            )
        if not self._seeded:
            self.reset()
        self._send_goal_level()
        self._send_restart_pools()
        if self._local is not None:
            out = self._local.step(action)
        else:
            out = _merge(self._gather("step", [action[b[0]:b[-1] + 1]
                                               for b in self._blocks]))
        self._record_goals(out)
        return _result(out)

    def row_groups(self, parts: int) -> list[np.ndarray]:
        """Up to ``parts`` groups, group ``g`` the ``g``-th part of every worker's block
        (one group, all rows, with a single worker or blocks smaller than ``parts``)."""
        self._check_idle()
        self._set_groups(parts)
        return [g.copy() for g in self._groups]

    def _set_groups(self, parts: int) -> None:
        k = min(max(1, int(parts)), min(len(b) for b in self._blocks))
        if self._local is not None:
            k = 1
        parts_of = [np.array_split(np.arange(len(b)), k) for b in self._blocks]
        self._group_local = [[p[g] for p in parts_of] for g in range(k)]
        self._groups = [np.concatenate([np.asarray(b)[p[g]] for b, p in
                                        zip(self._blocks, parts_of)]) for g in range(k)]

    def step_async(self, group: int, action: np.ndarray) -> None:
        """Send one step of ``group``'s rows to the workers (see :meth:`row_groups`)."""
        self._check_open()
        if group in self._in_flight:
            raise RuntimeError(f"group {group} already has a step in flight")
        rows = self._groups[group]
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (len(rows), self.action_size):
            raise ValueError(f"action shape {action.shape} != ({len(rows)}, "
                             f"{self.action_size}) for group {group}")
        if not self._seeded:
            self.reset()
        self._send_goal_level()
        self._send_restart_pools()
        if self._local is not None:
            self._pending_local = (group, action)
        else:
            start = 0
            for r, local in zip(self._remotes, self._group_local[group]):
                r.send("step_rows", (local, action[start:start + len(local)]))
                start += len(local)
        self._in_flight.append(group)

    def step_wait(self, group: int) -> StepResult:
        """The result of ``group``'s step in flight (its rows, in its row order)."""
        self._check_open()
        if not self._in_flight or self._in_flight[0] != group:
            raise RuntimeError(f"group {group} is not the next step in flight "
                               f"(in flight: {self._in_flight})")
        self._in_flight.pop(0)
        if self._local is not None and self._pending_local is not None:
            _, action = self._pending_local
            self._pending_local = None
            out = self._local.step(action, self._groups[group])
        else:
            out = _merge([r.recv() for r in self._remotes])
        self._record_goals(out)
        return _result(out)

    def _check_idle(self) -> None:
        self._check_open()
        if self._in_flight:
            raise RuntimeError(f"steps of groups {self._in_flight} are still in flight; "
                               "wait for them first")

    def render(self, index: int = 0, width: int = 320, height: int = 240) -> np.ndarray:
        """RGB frame ``[height, width, 3]`` of environment ``index`` (TinyRenderer)."""
        self._check_idle()
        if not 0 <= index < self.num_envs:
            raise IndexError(f"environment {index} of {self.num_envs}")
        for w, block in enumerate(self._blocks):
            if index in block:
                local = index - block[0]
                if self._local is not None:
                    return self._local.render(local, width, height)
                self._remotes[w].send("render", (local, width, height))
                return self._remotes[w].recv()
        raise IndexError(index)  # pragma: no cover

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the environment is closed")

    def close(self) -> None:
        """Stop the workers (or disconnect the local clients)."""
        if self._closed:
            return
        self._closed = True
        if self._local is not None:
            self._local.close()
        if self._remotes:
            self._finalizer()
