"""The collection loop: an exploratory policy on a vectorized environment, into a shard.

One :class:`ShardJob` is one worker's part of a ``collect``: it starts its own
environment (whose simulator may itself spread the copies over processes), loads the
policy if there is one, and writes its transitions with a :class:`TransitionWriter`.
A job is picklable, so workers can run in spawned processes (:func:`worker_main`).
"""

from __future__ import annotations

import importlib
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import checks
from ..errors import PluginError, UserError
from .writer import TransitionWriter

#: ``policy`` attribute of a dataset collected without a policy.
UNIFORM = "uniform-random"


@dataclass
class ShardJob:
    """Everything one worker needs (plain data, so it crosses process boundaries).

    Attributes:
        index: the worker's index.
        sim_target: ``module:attribute`` of the simulator factory.
        sim_name: the simulator plugin's name.
        sim_options: the simulator's full options.
        num_envs: copies this worker steps together.
        seed: this worker's seed (environment reset, action sampling).
        transitions: transitions to collect (rounded up to a multiple of ``num_envs``).
        path: the shard (or final dataset) to write.
        policy_run: a train-policy run directory, or ``None`` for uniform random actions.
        device: torch device of the policy.
        noise: standard deviation of Gaussian noise added to every action (then clipped).
        deterministic: take the policy's mean action instead of sampling it.
        attrs: dataset attributes shared by every shard.
        overwrite: replace an existing ``path``.
        sim_label: how errors name the simulator plugin (its entry point and
            distribution; empty: by its class).
        dynamics_run: a fit-dynamics run directory; with it every action is the
            planner's (``planner``, guided by the policy of ``policy_run``) instead of
            the policy's own.
        planner: the planner choice (name and full options) when ``dynamics_run`` is set.
    """

    index: int
    sim_target: str
    sim_name: str
    sim_options: dict[str, Any]
    num_envs: int
    seed: int
    transitions: int
    path: str
    policy_run: str | None = None
    device: str = "cpu"
    noise: float = 0.0
    deterministic: bool = False
    attrs: dict[str, Any] = field(default_factory=dict)
    overwrite: bool = False
    sim_label: str = ""
    dynamics_run: str | None = None
    planner: dict[str, Any] | None = None


def import_target(target: str) -> Any:
    """The plugin factory a ``module:attribute`` entry-point target names (instantiated)."""
    module, _, attr = target.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj() if isinstance(obj, type) else obj


class ActionSource:
    """Exploratory actions: a planner's, the policy's distribution (or uniform), plus
    Gaussian noise.

    Args:
        task: the environment's task (``observe`` builds the policy input).
        policy: a :class:`~lookahead_cli.contracts.Policy`, or ``None`` for uniform
            random actions in ``[-1, 1]``.
        noise: standard deviation of added Gaussian noise.
        deterministic: use the distribution's mean rather than a sample.
        seed: seed of the action randomness.
        device: torch device of the policy.
        planner: a :class:`~lookahead_cli.contracts.Planner` whose actions are taken
            instead of the policy's (``None``: the policy's).
    """

    def __init__(self, task: Any, policy: Any, noise: float, deterministic: bool, seed: int,
                 device: Any, planner: Any = None) -> None:
        import torch

        self.task, self.policy, self.noise = task, policy, float(noise)
        self.deterministic = deterministic
        self.planner = planner
        self.rng = np.random.default_rng(seed)
        self.device = torch.device(device)
        torch.manual_seed(seed)  # distribution samples use torch's global generator

    def reset(self) -> None:
        """A new episode batch begins (the planner forgets what it carried)."""
        if self.planner is not None:
            self.planner.reset()

    def __call__(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        import torch

        n = state.shape[0]
        if self.planner is not None:
            action = self.planner.plan(torch.as_tensor(state, device=self.device),
                                       torch.as_tensor(goal, device=self.device))
            action = action.detach().float().cpu().numpy()
        elif self.policy is None:
            action = self.rng.uniform(-1.0, 1.0, size=(n, self.task.action_size))
        else:
            with torch.no_grad():
                obs = self.task.observe(torch.as_tensor(state, device=self.device),
                                        torch.as_tensor(goal, device=self.device))
                dist, _value = self.policy.distribution_and_value(obs)
                action = (dist.mean if self.deterministic else dist.sample()).cpu().numpy()
        if self.noise > 0:
            action = action + self.rng.normal(0.0, self.noise, size=action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def run_shard(job: ShardJob, factory: Any = None, policy: Any = None,
              progress: Callable[[int, list[float]], None] | None = None,
              should_stop: Callable[[], bool] | None = None) -> dict[str, Any]:
    """Collect ``job.transitions`` transitions into ``job.path``.

    Args:
        job: the job.
        factory: the simulator factory (imported from ``job.sim_target`` if ``None``).
        policy: the loaded policy (loaded from ``job.policy_run`` if ``None`` and a run
            is given).
        progress: called at every step with the number of transitions added and the
            successes (goals reached) of the episodes that finished at that step.
        should_stop: polled every step; when it turns true the shard is kept as a
            partial file and the job ends.

    Returns:
        a summary: path (final or partial), transitions, episodes, episode statistics,
        seconds, whether it was interrupted.
    """
    import torch

    if factory is None:
        factory = import_target(job.sim_target)
        factory.plugin_label = job.sim_label or None
    options = factory.Options.model_validate(job.sim_options)
    if policy is None and job.policy_run is not None:
        from ..artifacts import load_policy_run

        policy = load_policy_run(Path(job.policy_run), torch.device(job.device)).policy
    env = checks.make_env(factory, options, job.num_envs, job.seed)
    started = time.perf_counter()
    stats: dict[str, list[float]] = {"episode_return": [], "episode_length": [],
                                     "episode_successes": []}
    interrupted = False
    with env:
        task = env.task
        check_policy(policy, task)
        planner = _teacher(job, task, policy) if job.dynamics_run is not None else None
        source = ActionSource(task, policy, job.noise, job.deterministic, job.seed, job.device,
                              planner)
        attrs = {**job.attrs, "seed": job.seed, "worker": job.index,
                 "control_dt": float(env.control_dt),
                 "max_episode_steps": int(env.max_episode_steps),
                 "task": task.describe(), "task_class": type(task).__name__}
        writer = TransitionWriter(Path(job.path), layout=task.layout,
                                  action_size=task.action_size, goal_size=task.goal_size,
                                  num_envs=env.num_envs, attrs=attrs, overwrite=job.overwrite)
        try:
            with writer:
                state, goal = env.reset(seed=job.seed)
                source.reset()
                for _ in range(math.ceil(job.transitions / env.num_envs)):
                    action = source(state, goal)
                    result = env.step(action)
                    done = np.asarray(result.terminated) | np.asarray(result.truncated)
                    next_state = result.state
                    finished: list[float] = []
                    if done.any():
                        next_state = np.where(done[:, None], result.info["final_state"],
                                              result.state)
                        for key, values in stats.items():
                            if key in result.info:
                                values.extend(np.asarray(result.info[key])[done].tolist())
                        if "episode_successes" in result.info:
                            finished = np.asarray(result.info["episode_successes"],
                                                  dtype=np.float64)[done].tolist()
                    writer.add(state, action, next_state, goal, result.reward, result.terminated,
                               result.truncated)
                    state, goal = result.state, result.goal
                    if progress is not None:
                        progress(env.num_envs, finished)
                    if should_stop is not None and should_stop():
                        interrupted = True
                        writer.abort()
                        break
        except PluginError as exc:  # the partial file can be merged; say where it is
            if writer.partial_path is not None:
                exc.partial_files.append(str(writer.partial_path))
            raise
    path = writer.final_path or writer.partial_path
    summary: dict[str, Any] = {
        "worker": job.index, "path": str(path) if path else None,
        "transitions": writer.num_transitions, "episodes": writer.num_episodes,
        "finished_episodes": len(stats["episode_length"]),
        "seconds": time.perf_counter() - started, "interrupted": interrupted,
    }
    for key, values in stats.items():
        clean = [v for v in values if np.isfinite(v)]
        summary[f"mean_{key}"] = float(np.mean(clean)) if clean else None
    return summary


def _teacher(job: ShardJob, task: Any, policy: Any) -> Any:
    """The planner a job's actions come from (``job.dynamics_run`` is set)."""
    import torch

    from ..artifacts import load_dynamics_run
    from ..config import PlannerChoice
    from ..planning.build import build_planner

    if policy is None:
        raise UserError("collect with a dynamics run plans with a policy: give --policy-run")
    device = torch.device(job.device)
    drun = load_dynamics_run(Path(str(job.dynamics_run)), device)
    return build_planner(PlannerChoice.model_validate(job.planner or {}), task, job.sim_name,
                         policy, drun, device, job.seed)


def check_policy(policy: Any, task: Any) -> None:
    """Refuse a policy whose observation or action size differs from the task's.

    Raises:
        UserError: naming both sizes.
    """
    if policy is None:
        return
    if int(policy.obs_size) != int(task.obs_size) or \
            int(policy.action_size) != int(task.action_size):
        raise UserError(f"the policy takes observations of {policy.obs_size} and gives "
                        f"{policy.action_size} actions, but this simulator's task has "
                        f"observations of {task.obs_size} and {task.action_size} actions "
                        f"(state layout {task.layout.describe()}); collect with the "
                        "simulator options the policy was trained with")


def worker_main(job: ShardJob, queue: Any, stop_event: Any = None) -> None:
    """Entry point of a spawned worker: runs the job, reports through ``queue``; stops
    (keeping a partial shard) on its own Ctrl-C or SIGTERM or when ``stop_event`` (a
    ``multiprocessing`` event the parent sets) is set.

    Messages: ``("progress", index, (n, successes))`` (transitions added and the
    successes of the episodes finished since the last message), ``("done", index,
    summary)``, ``("error", index, message)``.
    """
    import torch

    from ..runs import StopFlag

    torch.set_num_threads(1)
    pending, last = 0, time.perf_counter()
    finished: list[float] = []

    def progress(n: int, successes: list[float]) -> None:
        nonlocal pending, last, finished
        pending += n
        finished += successes
        now = time.perf_counter()
        if now - last > 0.2:
            queue.put(("progress", job.index, (pending, finished)))
            pending, last, finished = 0, now, []

    try:
        with StopFlag() as stop:
            def should_stop() -> bool:
                return stop() or (stop_event is not None and stop_event.is_set())

            summary = run_shard(job, progress=progress, should_stop=should_stop)
        if pending or finished:
            queue.put(("progress", job.index, (pending, finished)))
        queue.put(("done", job.index, summary))
    except PluginError as exc:  # the parent raises it again, with this traceback
        queue.put(("fault", job.index, (str(exc), "".join(traceback.format_exception(exc)))))
    except UserError as exc:
        queue.put(("error", job.index, str(exc)))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent as one line
        queue.put(("error", job.index, f"{type(exc).__name__}: {exc}"))
