"""A batch of environments in one process, with the task's episode rules.

:class:`EnvBatch` holds the copies of one backend through the small
:class:`HandPhysics` protocol that PyBullet and MuJoCo both implement, and applies the
in-hand task to them: it computes rewards with the task itself (one batched torch call
per step), draws a new goal after each success, and resets an environment in the same
step when its object falls or its time runs out. Each environment has its own random
streams, seeded from ``(seed, global env index)``, so a trajectory does not depend on
how environments are spread over workers. Nothing here imports a simulator.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import torch

from lookahead_cli.task.curriculum import GoalLevel

from .actuation import build_task, commands, write_action_tail
from .options import HandOptions

#: Keys of the arrays :meth:`EnvBatch.step` returns.
STEP_KEYS = ("state", "goal", "reward", "terminated", "truncated", "final_state", "success",
             "episode_return", "episode_length", "episode_successes", "teacher_goal",
             "on_level")

#: The simulator options a curriculum's schedule may change during a run
#: (``curriculum.schedule.option``): each rebuilds a copy's object at its next episode
#: start (:meth:`HandPhysics.set_object`); the object's outer size, and so its spawn,
#: stays.
RESHAPEABLE = ("rounding", "density")


class HandPhysics(Protocol):
    """``count`` copies of the hand and its object in one backend, in this process.

    Attributes:
        lower: lower limits (rad) of the 17 actuated joints, in state order.
        upper: their upper limits.
        pos_local: indices (into the 17) of the position-controlled joints, in action order.
        spawn: the object's resting position (m) on the level palm.
    """

    lower: np.ndarray
    upper: np.ndarray
    pos_local: np.ndarray
    spawn: np.ndarray

    def step(self, rows: np.ndarray, action: np.ndarray, out: np.ndarray) -> None:
        """One control step of copies ``rows`` (``action`` in ``[-1, 1]``, one row each):
        set the motor targets, run the substeps, write each copy's physical state
        (everything but ``prev_action``) into the matching row of ``out``."""

    def reset(self, i: int, joint_pos: np.ndarray, obj_pos: np.ndarray,
              obj_quat: np.ndarray) -> None:
        """Copy ``i``: joints at rest at ``joint_pos`` (motors holding them), the object
        at rest at ``obj_pos`` with orientation ``obj_quat`` ``(x, y, z, w)``."""

    def read(self, i: int, out: np.ndarray) -> None:
        """Copy ``i``'s physical state into ``out`` (one state row)."""

    def load_state(self, i: int, row: np.ndarray) -> None:
        """Copy ``i`` at the physical state of one task-state ``row`` (from scratch: no
        contact carried over); what the state leaves out is the backend's to choose."""

    def lowest_point(self, i: int, quat: np.ndarray) -> float:
        """How far below its centre copy ``i``'s object reaches in orientation ``quat``."""

    def set_object(self, i: int, options: HandOptions) -> None:
        """Give copy ``i`` the object of ``options`` (its name, size, density and
        rounding; only :data:`RESHAPEABLE` options differ from the copy's own), to take
        effect at the copy's next :meth:`reset` or :meth:`load_state`."""

    def render(self, i: int, width: int, height: int, goal: np.ndarray) -> np.ndarray:
        """An RGB frame ``[height, width, 3]`` of copy ``i`` with ``goal`` shown."""

    def close(self) -> None:
        """Free the copies."""


class PhysicsBuilder(Protocol):
    """Builds a backend's :class:`HandPhysics` (picklable: workers call it)."""

    options: HandOptions

    def __call__(self, count: int) -> HandPhysics:
        """``count`` copies."""


class EnvBatch:
    """Environments ``env_ids`` of a vector env, simulated in this process.

    Args:
        options: simulator options.
        physics: the copies, one per environment of ``env_ids``.
        env_ids: global indices of the environments held here (they seed the streams).
        autoreset: reset an environment in the step that ends its episode (vector-env
            style); ``False`` leaves it to the caller (single gymnasium env).
    """

    def __init__(self, options: HandOptions, physics: HandPhysics, env_ids: list[int],
                 autoreset: bool = True) -> None:
        self.options = options
        self.task = build_task(options)
        self.env_ids = list(env_ids)
        self.autoreset = autoreset
        self.physics = physics
        k = len(self.env_ids)
        layout = self.task.layout
        self.prev = layout.slice("prev_action")
        self.command = layout.slices().get("command")  # filtered actions only
        self.quat = layout.slice("object_quat")
        self.goal_level: GoalLevel | None = None
        #: the task rewards and goal draws use: ``task``, or under a curriculum's
        #: tolerance schedule the same task with its looser success tolerance
        self._scored = self.task
        self.state = np.zeros((k, layout.size), dtype=np.float32)
        self.goal = np.zeros((k, 4), dtype=np.float32)
        self.ep_return = np.zeros(k, dtype=np.float64)
        self.ep_length = np.zeros(k, dtype=np.int64)
        self.ep_successes = np.zeros(k, dtype=np.int64)
        self.lower, self.upper = physics.lower, physics.upper
        self.pos_local = np.asarray(physics.pos_local)
        self.spawn = physics.spawn
        self.max_steps = options.task.max_episode_steps
        #: each copy's time limit for its episode (shorter for a teacher start with
        #: demo_starts.episode_steps)
        self._limit = np.full(k, self.max_steps, dtype=np.int64)
        self._start_limits = np.zeros(0, dtype=np.int64)
        self._all = np.arange(k)
        #: states a share of episodes start from (set_restart_pool); none: spawns only
        self._restart_pool = np.zeros((0, layout.size), dtype=np.float32)
        self._restart_share = 0.0
        #: teacher states and goals a share of episodes start from (set_start_states)
        self._starts = np.zeros((0, layout.size), dtype=np.float32)
        self._start_goals = np.zeros((0, self.task.goal_size), dtype=np.float32)
        self._start_share = 0.0
        #: copies whose episode started from a teacher's state and has not yet reached
        #: or missed its first goal
        self._teacher_pending = np.zeros(k, dtype=bool)
        #: the simulator options (RESHAPEABLE ones) the level asks for, each copy's
        #: episode's, and whether each copy's episode runs under the level's
        self._wanted: tuple[tuple[str, float], ...] = ()
        self._copy_options: list[tuple[tuple[str, float], ...]] = [()] * k
        self._on_level = np.ones(k, dtype=bool)
        self._np: list[np.random.Generator] = []
        self._torch: list[torch.Generator] = []
        self.seed(0)

    # ------------------------------------------------------------------ seeding

    def seed(self, seed: int) -> None:
        """Restart every environment's random streams from ``(seed, env index)``."""
        self._np, self._torch = [], []
        for env_id in self.env_ids:
            seq = np.random.SeedSequence(entropy=int(seed) & (2**63 - 1), spawn_key=(env_id,))
            rng = np.random.default_rng(seq)
            gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
            self._np.append(rng)
            self._torch.append(gen)

    # ------------------------------------------------------------------ episodes

    def set_goal_level(self, level: GoalLevel | None) -> None:
        """Draw later goals near the object under a curriculum ``level`` (``None``: the
        task's ``goal_mode``); each copy takes the level's simulator options (its
        schedule's) when its next episode starts."""
        self.goal_level = level
        self._wanted = () if level is None else tuple(level.sim_options)
        self._on_level = np.array([c == self._wanted for c in self._copy_options])

        # a level may score goals otherwise than the task: a looser training tolerance,
        # or (the roll stage) the tilt metric; rewards and goal draws then use a copy
        own = self.task.options
        wanted = {
            "success_tolerance": own.success_tolerance if level is None or level.tolerance
            is None else level.tolerance,
            "goal_metric": own.goal_metric if level is None or level.goal_metric is None
            else level.goal_metric,
        }
        keys = set(wanted)
        if own.model_dump(include=keys) == wanted:
            self._scored = self.task
        elif self._scored.options.model_dump(include=keys) != wanted:
            task = self.options.task.model_copy(update=wanted)
            self._scored = build_task(self.options.model_copy(update={"task": task}))

    def _episode_options(self, i: int) -> tuple[tuple[str, float], ...]:
        """The simulator options copy ``i``'s new episode runs under: the level's, or
        for a review share of episodes one of its schedule's earlier values."""
        level = self.goal_level
        if level is None or level.review_share <= 0 or not level.sim_review:
            return self._wanted  # no draw at all: the spawns' streams unchanged
        rng = self._np[i]
        if rng.random() >= level.review_share:
            return self._wanted
        return level.sim_review[int(rng.integers(len(level.sim_review)))]

    def _new_goal(self, i: int) -> None:
        current = torch.from_numpy(self.state[i, self.quat])
        self.goal[i] = self._scored.sample_goal(current, self.goal_level,
                                                self._torch[i]).numpy()

    def set_restart_pool(self, pool: np.ndarray, share: float) -> None:
        """Start a ``share`` of later episodes from one of ``pool``'s states ``[P, S]``
        (drawn uniformly; an empty pool or share 0: spawns only)."""
        self._restart_pool = np.asarray(pool, dtype=np.float32).reshape(
            -1, self.task.layout.size)
        self._restart_share = float(share)

    def set_start_states(self, states: np.ndarray, goals: np.ndarray, share: float,
                         limits: np.ndarray | None = None) -> None:
        """Start a ``share`` of later episodes from a row of ``states`` ``[N, S]`` with
        the same row of ``goals`` ``[N, G]`` (drawn uniformly; share 0: none), the
        episode from row ``k`` lasting at most ``limits[k]`` steps (None, and at most:
        the task's time limit)."""
        self._starts = np.asarray(states, dtype=np.float32).reshape(-1, self.task.layout.size)
        self._start_goals = np.asarray(goals, dtype=np.float32).reshape(
            -1, self.task.goal_size)
        self._start_share = float(share)
        self._start_limits = np.minimum(
            self.max_steps, np.full(len(self._starts), self.max_steps) if limits is None
            else np.asarray(limits, dtype=np.int64))

    def _load(self, i: int, row: np.ndarray) -> None:
        """Set environment ``i`` to the state ``row`` (as the oracle model sets a row)."""
        self.physics.load_state(i, row)
        self.physics.read(i, self.state[i])
        self.state[i, self.prev] = row[self.prev]
        if self.command is not None:
            self.state[i, self.command] = row[self.command]

    def _start_from_teacher(self, i: int) -> bool:
        """Start environment ``i``'s episode from a teacher's state and goal, if it draws
        one."""
        if self._start_share <= 0.0 or not len(self._starts):
            return False  # no draw at all: the spawns' streams unchanged
        rng = self._np[i]
        if rng.random() >= self._start_share:
            return False
        k = int(rng.integers(len(self._starts)))
        self._load(i, self._starts[k])
        self.goal[i] = self._start_goals[k]
        self._teacher_pending[i] = True
        self._limit[i] = self._start_limits[k]
        return True

    def _restart(self, i: int) -> bool:
        """Start environment ``i``'s episode from a pool state, if it draws one."""
        if self._restart_share <= 0.0:  # no draw at all: the spawns' streams unchanged
            return False
        rng = self._np[i]
        if rng.random() >= self._restart_share or not len(self._restart_pool):
            return False
        self._load(i, self._restart_pool[rng.integers(len(self._restart_pool))])
        return True

    def reset_one(self, i: int) -> None:
        """Start a new episode in environment ``i``: joints, object (from a spawn, or
        from a restart pool's state), goal, statistics."""
        self.ep_return[i] = 0.0
        self.ep_length[i] = 0
        self.ep_successes[i] = 0
        self._teacher_pending[i] = False
        self._limit[i] = self.max_steps
        wanted = self._episode_options(i)
        if self._copy_options[i] != wanted:
            self.physics.set_object(i, self.options.model_copy(update=dict(wanted)))
            self._copy_options[i] = wanted
        self._on_level[i] = wanted == self._wanted
        if self._start_from_teacher(i):
            return
        if self._restart(i):
            self._new_goal(i)
            return
        o = self.options
        rng = self._np[i]
        orientation = self.task.sample_spawn(self._torch[i]).double().numpy()
        q = np.zeros(len(self.lower))
        u = rng.random(len(self.pos_local))
        lo, hi = self.lower[self.pos_local], self.upper[self.pos_local]
        # IsaacGymEnvs: default + noise * (u * (upper - lower) + lower - default), default 0.
        q[self.pos_local] = o.reset_joint_noise * (u * (hi - lo) + lo)
        xy = rng.uniform(-1.0, 1.0, 2) * o.reset_position_noise
        physics = self.physics
        height = physics.lowest_point(i, orientation) + o.drop_height
        pos = np.array([self.spawn[0] + xy[0], self.spawn[1] + xy[1], height])
        physics.reset(i, q, pos, orientation)
        physics.read(i, self.state[i])
        prev = -np.ones(self.task.action_size, dtype=np.float32)
        prev[: len(self.pos_local)] = 2.0 * (q[self.pos_local] - lo) / (hi - lo) - 1.0
        self.state[i, self.prev] = prev
        if self.command is not None:  # the first command holds the reset pose
            self.state[i, self.command] = prev
        self._new_goal(i)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Reset every environment (reseeding first when ``seed`` is given)."""
        if seed is not None:
            self.seed(seed)
        for i in range(len(self.env_ids)):
            self.reset_one(i)
        return self.state.copy(), self.goal.copy()

    def step(self, action: np.ndarray, rows: np.ndarray | None = None
             ) -> dict[str, np.ndarray]:
        """One control step of environments ``rows`` (default: all, in order); the arrays
        of :data:`STEP_KEYS` hold those rows only, in that order."""
        every = rows is None
        idx = self._all if every else np.asarray(rows, dtype=np.int64)
        a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        nxt = np.empty((len(idx), self.state.shape[1]), dtype=self.state.dtype)
        state = self.state if every else self.state[idx]
        goal = self.goal if every else self.goal[idx]
        command = commands(self.task, state, a)
        self.physics.step(idx, command, nxt)
        write_action_tail(self.task, nxt, a, command)
        with torch.no_grad():
            r, s, f = self._scored.transition(torch.from_numpy(state), torch.from_numpy(a),
                                           torch.from_numpy(nxt), torch.from_numpy(goal))
        # fresh arrays of their own: handed out without copies
        reward, success, terminated = r.numpy(), s.numpy(), f.numpy()
        self.ep_return[idx] += reward
        self.ep_length[idx] += 1
        self.ep_successes[idx] += success
        truncated = (self.ep_length[idx] >= self._limit[idx]) & ~terminated
        done = terminated | truncated
        # a teacher-started episode's first goal: 1 reached, -1 missed (the episode
        # ended first), 0 no outcome this step
        pending = self._teacher_pending[idx]
        teacher_goal = np.where(pending & success, 1, np.where(pending & done, -1, 0))
        self._teacher_pending[idx] = pending & ~success & ~done
        out = {"reward": reward, "terminated": terminated, "truncated": truncated,
               "final_state": nxt, "success": success,
               "teacher_goal": teacher_goal.astype(np.int8),
               "on_level": self._on_level[idx].copy()}
        if done.any():
            nan = np.float32(np.nan)
            out["episode_return"] = np.where(done, self.ep_return[idx], nan).astype(np.float32)
            out["episode_length"] = np.where(done, self.ep_length[idx], nan).astype(np.float32)
            out["episode_successes"] = np.where(done, self.ep_successes[idx],
                                                nan).astype(np.float32)
        else:
            nan = np.full(len(idx), np.nan, dtype=np.float32)
            out["episode_return"], out["episode_length"] = nan, nan.copy()
            out["episode_successes"] = nan.copy()
        self.state[idx] = nxt
        for j in np.flatnonzero(success & ~done):
            self._new_goal(int(idx[j]))
        if self.autoreset:
            for j in np.flatnonzero(done):
                self.reset_one(int(idx[j]))
        out["state"] = self.state[idx]
        out["goal"] = self.goal[idx]
        return out

    # ------------------------------------------------------------------ misc

    def render(self, i: int, width: int, height: int) -> np.ndarray:
        """RGB frame of environment ``i`` with its goal shown beside the hand."""
        return self.physics.render(i, width, height, self.goal[i].astype(np.float64))

    def info(self) -> dict[str, Any]:
        """Sizes a caller needs before the first step."""
        return {"state_size": self.task.layout.size, "action_size": self.task.action_size}

    def close(self) -> None:
        """Free the copies."""
        self.physics.close()
