"""``lookahead benchmark train``: training throughput against the bare simulator.

In one run: train the policy plugin end to end on a vectorized environment
(``samples_per_s``: rollouts, updates, logging, checkpoints) and, after every training
iteration, step a twin of that environment (same plugin, options and number of copies)
with uniform random actions for as many samples (``sim_samples_per_s``). The training
rate leaves out the first iteration, which also builds the trainer (reported as
``first_iteration_s``); ``wall_s`` is the whole training time. Interleaving
the two keeps them under the same machine load, which on a shared machine swings either
rate by 2x from one minute to the next. ``sim_fraction`` is the share of the training
time spent inside ``env.step``. The ratio says how much
of the simulator's speed training keeps (target: at least 0.75). The final episode
statistics make the same command a learning benchmark, e.g.
``lookahead benchmark train --config examples/ppo-pendulum.yaml``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import Field

from .. import checks, runs, training
from ..contracts import TrainingOutcome
from ..stages.train import TrainPolicyConfig
from .common import Session, command, err_console
from .options import FROM_SIMULATOR, field_option, flags


class BenchTrainConfig(TrainPolicyConfig):
    """Config of ``benchmark train`` (a train-policy config with benchmark defaults)."""

    steps: int = Field(20_000, gt=0, description="Training steps, summed over copies.")
    keep_transitions: bool = Field(False, description="Also write the transitions "
                                   "(measures the dataset writer's cost too).")
    sim_steps: int = Field(5_000, gt=0, description="Upper bound of the warm-up "
                           "random-action steps of the twin environment.")
    target_reward: float | None = Field(None, description="If set, the report says "
                                        "whether the final episode reward reached it.")


def _sim_rate(env: Any, steps: int, seed: int) -> float:
    """Random-action steps per second of ``env`` over ``steps`` samples (after a reset)."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    n, a = env.num_envs, env.task.action_size
    iters = max(1, steps // n)
    actions = rng.uniform(-1.0, 1.0, size=(iters, n, a)).astype(np.float32)
    t = time.perf_counter()
    for i in range(iters):
        env.step(actions[i])
    return iters * n / (time.perf_counter() - t)


StepsOpt = field_option(BenchTrainConfig, "steps", "--steps")
NumEnvsOpt = field_option(BenchTrainConfig, "num_envs", "--num-envs")


@command("benchmark-train", plugins=("sim", "policy"), shortcuts=FROM_SIMULATOR)
def train(
    session: Session,
    steps: StepsOpt = None,
    num_envs: NumEnvsOpt = None,
) -> None:
    """Samples/s of end-to-end training (after its first iteration) and of the same
    environment with random actions."""
    resolved = session.resolve(BenchTrainConfig, flags=flags({
        "steps": steps, "num_envs": num_envs}))
    cfg: BenchTrainConfig = resolved.config
    device_t = runs.resolve_device(cfg.device)
    if cfg.torch_threads:
        torch.set_num_threads(cfg.torch_threads)
    runs.seed_everything(cfg.seed)
    with tempfile.TemporaryDirectory(prefix="lookahead-bench-train-") as tmp:
        run = runs.RunDir(Path(session.run_dir) if session.run_dir else Path(tmp) / "run",
                          "benchmark-train")
        report = _bench(run, resolved, cfg, device_t)
    session.finish(None, report)


class _Interleaved:
    """Wraps the trainer's ``log``: after each iteration, a twin environment (same plugin,
    options and copies) is stepped with random actions for as many samples as the
    iteration trained, so that both rates see the same machine load.

    The training rate is timed from the first ``log`` call on: the first iteration also
    holds one-off work (building the networks and optimiser, imports, the first reset),
    which is reported apart as ``first_iteration_s``.

    Args:
        twin: the twin environment (reset here).
        log: the monitor's ``log``.
        seed: seed of the twin and of its random actions.
        start: ``time.perf_counter()`` when the trainer was called.
    """

    def __init__(self, twin: Any, log: Any, seed: int, start: float) -> None:
        self.twin = twin
        self.log = log
        self.rng = np.random.default_rng(seed)
        twin.reset(seed=seed)
        self.start = start
        self.resumed = start  # when training last got the machine back from the twin
        self.first_iteration_s: float | None = None
        self.last_step = 0
        self.train_steps = 0
        self.train_seconds = 0.0
        self.sim_steps = 0
        self.sim_seconds = 0.0

    def __call__(self, step: int, metrics: dict[str, Any]) -> None:
        now = time.perf_counter()
        if self.first_iteration_s is None:
            self.first_iteration_s = now - self.start
        else:
            self.train_seconds += now - self.resumed
            self.train_steps += step - self.last_step
        self.log(step, metrics)
        n, a = self.twin.num_envs, self.twin.task.action_size
        iters = max(1, (step - self.last_step) // n)
        self.last_step = step
        actions = self.rng.uniform(-1.0, 1.0, size=(iters, n, a)).astype(np.float32)
        t = time.perf_counter()
        for i in range(iters):
            self.twin.step(actions[i])
        self.sim_seconds += time.perf_counter() - t
        self.sim_steps += iters * n
        self.resumed = time.perf_counter()

    def rate(self, steps_done: int, end: float) -> float:
        """Training samples/s after the first iteration (over all of it if only one)."""
        seconds, steps = self.train_seconds, self.train_steps
        if steps_done > self.last_step:  # steps after the last log (a stopped run)
            seconds += end - self.resumed
            steps += steps_done - self.last_step
        if steps <= 0 or seconds <= 0:  # a single iteration: count it whole
            whole = end - self.start - self.sim_seconds
            return steps_done / whole if whole > 0 else float("nan")
        return steps / seconds


def _bench(run: runs.RunDir, resolved: Any, cfg: BenchTrainConfig,
           device: torch.device) -> dict[str, Any]:
    sim_factory, sim_opts = resolved.factory("sim"), resolved.options("sim")
    pol_factory, pol_opts = resolved.factory("policy"), resolved.options("policy")
    tpath = run.file("transitions.h5") if cfg.keep_transitions else None
    with (runs.StopFlag() as stop,
          checks.make_env(sim_factory, sim_opts, cfg.num_envs, cfg.seed) as env,
          checks.make_env(sim_factory, sim_opts, cfg.num_envs, cfg.seed + 1) as twin):
        warm = _sim_rate(twin, min(cfg.sim_steps, 20 * cfg.num_envs), cfg.seed)
        err_console.print(f"training {cfg.steps} steps, stepping a twin of the {cfg.num_envs} "
                          "envs with random actions after each iteration ...", highlight=False)
        with (training.transition_sink(tpath, env.task.layout, env.task.action_size,
                                       env.task.goal_size, env.num_envs,
                                       {"source": "benchmark-train"}) as sink,
              training.TrainingMonitor(run, cfg.steps, 0, err_console, tensorboard=True,
                                       print_every_s=cfg.print_every_s,
                                       plot_every_s=0) as monitor):
            ctx = training.make_context(run, cfg.steps, device, cfg.seed, None, monitor,
                                        stop, sink)
            t = time.perf_counter()
            inter = _Interleaved(twin, monitor.log, cfg.seed + 1, t)
            ctx.log = inter
            policy = pol_factory.train(env, pol_opts, ctx)
            end = time.perf_counter()
    total = end - t
    wall = total - inter.sim_seconds
    sim_sps = inter.sim_steps / inter.sim_seconds if inter.sim_seconds > 0 else warm
    trained = policy.trained_steps if isinstance(policy, TrainingOutcome) else 0
    steps_done = int(trained or monitor.step)
    train_sps = inter.rate(steps_done, end)
    last = monitor.last
    reward = last.get("episode_reward")
    in_env = last.get("sim_fraction")
    report: dict[str, Any] = {
        "sim": cfg.sim.name, "sim_options": cfg.sim.options, "policy": cfg.policy.name,
        "num_envs": cfg.num_envs, "device": str(device),
        "torch_threads": torch.get_num_threads(), "steps": steps_done, "wall_s": wall,
        "first_iteration_s": inter.first_iteration_s,
        "samples_per_s": train_sps, "sim_samples_per_s": sim_sps,
        "ratio": train_sps / sim_sps if sim_sps > 0 else None,
        "sim_fraction": in_env * total / wall if in_env is not None and wall > 0 else None,
        "random_steps": inter.sim_steps,
        "episode_reward": reward, "average_reward": last.get("average_reward"),
        "consecutive_successes": last.get("consecutive_successes"),
        "episode_length": last.get("episode_length"), "episodes": last.get("episodes"),
    }
    if cfg.target_reward is not None:
        report["target_reward"] = cfg.target_reward
        report["reached_target"] = reward is not None and reward >= cfg.target_reward
    return report
