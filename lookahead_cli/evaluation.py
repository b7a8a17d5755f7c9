"""Running controllers (the plain policy, a planner) on a simulator and summarising them.

Fair comparison: :func:`evaluate` plays episodes in *waves* of ``num_envs``. Wave ``w``
resets the environment with seed ``seed + w * num_envs`` and plays only the first
episode of each copy (rows that finished keep stepping with zero actions, and their
autoreset episodes are ignored). Every controller evaluated with the same ``seed`` and
``num_envs`` therefore starts episode ``k`` from the same initial state and goal, and
sees the same goal sequence as long as the simulator draws each copy's goals from a
stream of its reset seed (the simulator contract: "the same seed gives the same initial
states, goals and trajectories").

Metrics (the paper's, and ``shared/design.md``):

* average reward: per-step reward averaged over an episode (total / length), then the
  mean and 95% Student-t confidence interval over episodes;
* consecutive successes: goals reached in an episode before it resets;
* episode length: steps until reset (at most ``max_episode_steps``);
* timesteps per success: ``max_episode_steps / mean successes`` (the paper's
  600 / successes); ``None`` (JSON ``null``, shown as inf) when no goal was reached;
* runtime per success: timesteps per success times the measured wall-clock seconds of
  one control step (controller plus simulator) with one environment.
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
import torch

from .contracts import GoalGeometry, Planner, Policy, Task, VectorEnv
from .errors import UserError
from .metrics import mean_ci95

# --------------------------------------------------------------------------- controllers


class Controller(abc.ABC):
    """Something that picks one action per environment from states and goals.

    Attributes:
        name: the method's name in tables (``ppo``, ``ppo-mpc``).
    """

    name: str = "controller"

    @abc.abstractmethod
    def act(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Actions ``[B, A]`` in ``[-1, 1]`` for states ``[B, S]`` and goals ``[B, G]``."""

    def reset(self) -> None:
        """Called before each wave of episodes."""


class PolicyController(Controller):
    """The plain policy on ``task.observe(state, goal)``.

    Args:
        task: gives the observation.
        policy: the trained policy.
        deterministic: use the mean action (the default in plan-eval) or sample.
        name: the method's name.
    """

    def __init__(self, task: Task, policy: Policy, deterministic: bool = True,
                 name: str = "ppo") -> None:
        self.task, self.policy, self.deterministic, self.name = task, policy, deterministic, name

    @torch.inference_mode()
    def act(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        obs = self.task.observe(state, goal)
        return self.policy.act(obs, deterministic=self.deterministic).clamp(-1.0, 1.0)


class PlannerController(Controller):
    """A :class:`~lookahead_cli.contracts.Planner` as a controller."""

    def __init__(self, planner: Planner, name: str = "ppo-mpc") -> None:
        self.planner, self.name = planner, name

    def act(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.planner.plan(state, goal)

    def reset(self) -> None:
        self.planner.reset()


# --------------------------------------------------------------------------- episodes


@dataclass
class EpisodeResult:
    """One finished episode.

    Attributes:
        episode: index in evaluation order; the same index is the same start for every
            controller evaluated with the same seed and number of environments.
        seed: the reset seed of the episode's wave.
        env_index: the copy that played it.
        total_reward: sum of per-step rewards.
        length: control steps until reset.
        successes: goals reached (consecutive successes).
        fell: the episode ended by the task (terminated) rather than the time limit.
        closest: for a task with :class:`~lookahead_cli.contracts.GoalGeometry`, the
            closest approach (rad) to the episode's last goal, the one it did not reach
            (0 when it ended on a success): how near a policy that reaches no goal
            came. ``None`` for other tasks.
    """

    episode: int
    seed: int
    env_index: int
    total_reward: float
    length: int
    successes: int
    fell: bool
    closest: float | None = None

    @property
    def average_reward(self) -> float:
        """Per-step reward averaged over the episode."""
        return self.total_reward / max(self.length, 1)

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "average_reward": self.average_reward}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeResult:
        """The episode :meth:`to_dict` wrote (derived keys such as ``average_reward``
        are left out)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def _tensor(x: np.ndarray, device: torch.device) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x, dtype=np.float32), device=device)


def wave_seed(seed: int, wave: int, num_envs: int) -> int:
    """Reset seed of wave ``wave`` (copies of one wave never share a seed with another's)."""
    return int(seed) + wave * int(num_envs)


def evaluate(
    env: VectorEnv,
    controller: Controller,
    episodes: int,
    seed: int,
    device: torch.device,
    on_episode: Callable[[EpisodeResult], None] | None = None,
) -> list[EpisodeResult]:
    """Play ``episodes`` episodes of ``controller`` on ``env``, in waves (see the module).

    Args:
        env: the vectorized environment (not closed here).
        controller: what acts.
        episodes: number of episodes to finish.
        seed: base reset seed; the same seed gives the same starts to every controller.
        device: where states and goals are handed to the controller.
        on_episode: called with each finished episode (progress display).

    Returns:
        The episodes, ordered by ``episode``.

    Raises:
        UserError: for ``episodes < 1``; RuntimeError if the simulator never ends an
            episode.
    """
    if episodes < 1:
        raise UserError(f"episodes must be at least 1, got {episodes}")
    n, action_size = env.num_envs, env.task.action_size
    limit = 2 * int(env.max_episode_steps) + 10
    geometry = env.task if isinstance(env.task, GoalGeometry) else None
    out: list[EpisodeResult] = []
    for wave in range(math.ceil(episodes / n)):
        wseed = wave_seed(seed, wave, n)
        count = min(n, episodes - wave * n)
        state, goal = env.reset(seed=wseed)
        controller.reset()
        active = np.zeros(n, dtype=bool)
        active[:count] = True
        total = np.zeros(n, dtype=np.float64)
        length = np.zeros(n, dtype=np.int64)
        successes = np.zeros(n, dtype=np.int64)
        closest = np.full(n, np.inf)  # to the goal in force, since it was drawn
        steps = 0
        while active.any():
            rows = np.flatnonzero(active)
            action = np.zeros((n, action_size), dtype=np.float32)
            chosen = controller.act(_tensor(state[rows], device), _tensor(goal[rows], device))
            action[rows] = chosen.detach().float().cpu().numpy()
            res = env.step(action)
            total[rows] += res.reward[rows]
            length[rows] += 1
            reached = np.zeros(n, dtype=bool)
            if "success" in res.info:
                reached = np.asarray(res.info["success"], dtype=bool)
                successes[rows] += reached[rows]
            if geometry is not None:
                with torch.no_grad():
                    d = geometry.rotation_distance(torch.as_tensor(res.info["final_state"]),
                                                   torch.as_tensor(goal))
                closest = np.minimum(closest, d.double().numpy())
            done = (np.asarray(res.terminated) | np.asarray(res.truncated)) & active
            for i in np.flatnonzero(done):
                near = None if geometry is None else 0.0 if reached[i] else float(closest[i])
                stats = EpisodeResult(wave * n + int(i), wseed, int(i), float(total[i]),
                                     int(length[i]), int(successes[i]),
                                     bool(res.terminated[i]), near)
                out.append(stats)
                if on_episode is not None:
                    on_episode(stats)
            active &= ~done
            closest[reached | done] = np.inf  # a new goal (or episode) from here
            state, goal = res.state, res.goal
            steps += 1
            if steps > limit:
                raise RuntimeError(
                    f"{type(env).__name__} ran {steps} steps without ending every episode "
                    f"(max_episode_steps={env.max_episode_steps})"
                )
    return sorted(out, key=lambda s: s.episode)


def seconds_per_step(
    env: VectorEnv,
    controller: Controller,
    steps: int,
    seed: int,
    device: torch.device,
    warmup: int = 3,
) -> tuple[float, float]:
    """Measured wall-clock seconds of one control step with ``env`` (one copy, usually).

    Args:
        env: the environment to time on (its ``num_envs`` copies are all driven).
        controller: what acts.
        steps: timed control steps (after ``warmup`` untimed ones).
        seed: reset seed.
        device: where the controller computes.
        warmup: untimed steps first (allocations, lazy initialisation).

    Returns:
        ``(seconds per control step, controller seconds per step)``; the first counts
        the controller and the simulator step.
    """
    state, goal = env.reset(seed=seed)
    controller.reset()
    total = act_time = 0.0
    for k in range(warmup + steps):
        t0 = time.perf_counter()
        action = controller.act(_tensor(state, device), _tensor(goal, device))
        action_np = action.detach().float().cpu().numpy()
        t1 = time.perf_counter()
        res = env.step(action_np)
        t2 = time.perf_counter()
        if k >= warmup:
            total += t2 - t0
            act_time += t1 - t0
        state, goal = res.state, res.goal
    return total / max(steps, 1), act_time / max(steps, 1)


def record_episode(
    env: VectorEnv,
    controller: Controller,
    seed: int,
    device: torch.device,
    width: int = 320,
    height: int = 240,
    stride: int = 1,
    max_steps: int | None = None,
) -> list[np.ndarray]:
    """RGB frames of copy 0's first episode after ``env.reset(seed)``.

    Args:
        stride: keep every ``stride``-th frame (plus the first).
        max_steps: stop after this many steps (default: the episode's end).
    """
    state, goal = env.reset(seed=seed)
    controller.reset()
    frames = [env.render(0, width, height)]
    for k in range(max_steps or env.max_episode_steps):
        action = controller.act(_tensor(state, device), _tensor(goal, device))
        res = env.step(action.detach().float().cpu().numpy())
        ended = bool(res.terminated[0] or res.truncated[0])
        if (k + 1) % stride == 0 and not ended:
            frames.append(env.render(0, width, height))
        if ended:
            break
        state, goal = res.state, res.goal
    return frames


def side_by_side(left: Sequence[np.ndarray], right: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Frames of two videos next to each other; the shorter one holds its last frame."""
    length = max(len(left), len(right))
    out = []
    for k in range(length):
        a = left[min(k, len(left) - 1)]
        b = right[min(k, len(right) - 1)]
        out.append(np.concatenate([a, b], axis=1))
    return out


# --------------------------------------------------------------------------- summaries


def summarize(
    stats: Sequence[EpisodeResult],
    *,
    method: str,
    max_episode_steps: int,
    seconds_per_step: float | None = None,
    controller_seconds_per_step: float | None = None,
    **context: Any,
) -> dict[str, Any]:
    """One table row from a controller's episodes.

    Args:
        stats: the episodes.
        method: the method's name (``ppo``, ``ppo-mpc``).
        max_episode_steps: the time limit (600 in the paper), for timesteps per success.
        seconds_per_step: measured seconds per control step with one environment, or
            ``None`` if not measured (then runtime per success is ``None`` too).
        controller_seconds_per_step: the controller's share of it.
        **context: extra columns put first (``object``, ``actuation``, ...).

    Returns:
        A JSON-friendly row (``None`` where a value is undefined).
    """
    avg = [s.average_reward for s in stats]
    succ = [s.successes for s in stats]
    mean_r, lo_r, hi_r = mean_ci95(avg)
    mean_s, lo_s, hi_s = mean_ci95(succ)
    mean_len = float(np.mean([s.length for s in stats])) if stats else float("nan")
    tps = max_episode_steps / mean_s if stats and mean_s > 0 else None
    runtime = tps * seconds_per_step if tps is not None and seconds_per_step is not None else None
    near = [s.closest for s in stats if s.closest is not None]
    return {
        "method": method,
        **context,
        "episodes": len(stats),
        # the median too: one early success (a 250-point bonus) moves the mean a lot
        "average_reward": {"mean": mean_r, "ci95": [lo_r, hi_r],
                           "median": float(np.median(avg)) if stats else float("nan")},
        "consecutive_successes": mean_s,
        "consecutive_successes_ci95": [lo_s, hi_s],
        "episode_length": mean_len,
        "fall_rate": float(np.mean([s.fell for s in stats])) if stats else float("nan"),
        # how near the episodes came to the goal they did not reach (GoalGeometry tasks)
        "closest_approach": {"mean": float(np.mean(near)), "median": float(np.median(near))}
        if near else None,
        "timesteps_per_success": tps,
        "runtime_per_success_s": runtime,
        "seconds_per_step": seconds_per_step,
        "controller_seconds_per_step": controller_seconds_per_step,
    }


def paired_gain(
    base: Sequence[EpisodeResult], other: Sequence[EpisodeResult]
) -> dict[str, Any]:
    """How much ``other`` beats ``base`` in average reward, episode by episode.

    Episodes are paired by index (same start). Returns the mean paired difference with
    its 95% interval and the relative gain of the means in percent (``None`` if the
    base mean is 0).
    """
    by_index = {s.episode: s for s in base}
    pairs = [(by_index[s.episode], s) for s in other if s.episode in by_index]
    diff = [o.average_reward - b.average_reward for b, o in pairs]
    mean_d, lo_d, hi_d = mean_ci95(diff)
    base_mean = float(np.mean([b.average_reward for b, _ in pairs])) if pairs else float("nan")
    other_mean = float(np.mean([o.average_reward for _, o in pairs])) if pairs else float("nan")
    pct = None
    if pairs and base_mean != 0.0 and math.isfinite(base_mean):
        pct = 100.0 * (other_mean - base_mean) / abs(base_mean)
    return {
        "episodes": len(pairs),
        "average_reward_difference": {"mean": mean_d, "ci95": [lo_d, hi_d]},
        "average_reward_gain_pct": pct,
    }


def episodes_csv(results: dict[str, Sequence[EpisodeResult]]) -> str:
    """Every episode of every method as CSV text (``method`` first)."""
    import csv
    import io

    columns = ["method", "episode", "seed", "env_index", "total_reward", "length",
               "average_reward", "successes", "fell", "closest"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for method, stats in results.items():
        for s in stats:
            writer.writerow({"method": method, **s.to_dict()})
    return buf.getvalue()
