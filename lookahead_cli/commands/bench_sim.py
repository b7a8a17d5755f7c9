"""``lookahead benchmark sim``: control steps per second of the simulator.

In one run, on the same random actions: a plain loop of the simulator's own calls
(``raw_steps_per_s``, from the plugin's optional ``raw_steps_per_s`` hook: for PyBullet
the motor commands, physics substeps and state reads, with no wrapper), then the
vectorized environment with 1 and with 2 worker processes (``env_steps_per_s_1_worker``,
``env_steps_per_s_2_workers``: control steps per second over all copies). Each figure is
the best of ``repeats`` interleaved measurements, which keeps other processes' load out
of the comparison as far as it can; the raw loop and the one-worker env (which runs in
this process) are also timed in CPU time of this process (``*_cpu_*``), which load
disturbs less; for two workers, ``env_cpu_steps_per_s_2_workers`` divides the steps by
the CPU time of the busiest process (either worker or this one), read from ``/proc``
where the environment names its ``worker_pids``: the rate two free cores would give.
Targets: one worker at least 0.9 of raw, two workers at least 1.8 times one (needs two
free cores).
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np
from pydantic import Field

from ..config import CommandConfig, SimulatorChoice
from ..contracts import RawStepRate, WorkerProcesses
from .common import (
    Session,
    SimOpt,
    command,
    err_console,
)
from .options import FROM_SIMULATOR, field_option, flags

TARGET_ONE_WORKER = 0.9
TARGET_TWO_WORKERS = 1.8


class BenchSimConfig(CommandConfig):
    """Config of ``benchmark sim``."""

    sim: SimulatorChoice = Field(default_factory=SimulatorChoice,
                                 description="Simulator plugin and its options.")
    envs: int = Field(16, ge=2, description="Environments (copies) in every measurement.")
    steps: int = Field(150, ge=1, description="Timed control steps per measurement (each "
                       "copy steps this many times).")
    warmup: int = Field(10, ge=0, description="Untimed control steps before each env's "
                        "first measurement.")
    repeats: int = Field(3, ge=1, description="Interleaved measurements of each figure; "
                         "the best counts.")


EnvsOpt = field_option(BenchSimConfig, "envs", "--envs")
StepsOpt = field_option(BenchSimConfig, "steps", "--steps")
RepeatsOpt = field_option(BenchSimConfig, "repeats", "--repeats")


@command("benchmark-sim", plugins=("sim",), common=("config", "set_"),
         shortcuts=FROM_SIMULATOR)
def sim(
    session: Session,
    envs: EnvsOpt = None,
    steps: StepsOpt = None,
    repeats: RepeatsOpt = None,
    sim_name: SimOpt = None,
) -> None:
    """Simulator speed: a plain loop against the vector env with 1 and 2 workers."""
    resolved = session.resolve(BenchSimConfig, flags=flags(
        {"envs": envs, "steps": steps, "repeats": repeats}))
    cfg = resolved.config
    factory, options = resolved.factory("sim"), resolved.options("sim")
    report = _measure(cfg, factory, options)
    session.finish(None, report, _markdown(report))


def _measure(cfg: BenchSimConfig, factory: Any, options: Any) -> dict[str, Any]:
    task = factory.make_task(options)
    rng = np.random.default_rng(cfg.seed)
    actions = rng.uniform(-1.0, 1.0, (cfg.steps, cfg.envs, task.action_size)).astype(np.float32)
    raw_hook = factory.raw_steps_per_s if isinstance(factory, RawStepRate) else None
    envs: dict[int, Any] = {}
    startup: dict[int, float] = {}
    best: dict[str, float] = {}
    try:
        for workers in (1, 2):
            opts = options.model_copy(update={"num_workers": workers}) \
                if "num_workers" in type(options).model_fields else options
            t = time.perf_counter()
            env = factory.make_env(opts, cfg.envs, cfg.seed)
            envs[workers] = env
            env.reset(seed=cfg.seed)
            for a in actions[: cfg.warmup]:
                env.step(a)
            startup[workers] = time.perf_counter() - t
        for r in range(cfg.repeats):
            if raw_hook is not None:
                _keep_best(best, "raw", raw_hook(options, cfg.envs, actions))
                _keep_best(best, "raw_cpu", raw_hook(options, cfg.envs, actions,
                                                     clock=time.process_time))
            for workers, env in envs.items():
                _keep_best(best, f"env{workers}", _env_rate(env, actions, cfg.seed))
            _keep_best(best, "env1_cpu", _env_rate(envs[1], actions, cfg.seed,
                                                   clock=time.process_time))
            projected = _busiest_cpu_rate(envs[2], actions, cfg.seed)
            if projected is not None:
                _keep_best(best, "env2_cpu", projected)
            err_console.print(
                f"repeat {r + 1}/{cfg.repeats}: raw {best.get('raw', float('nan')):.0f}, "
                f"1 worker {best['env1']:.0f}, 2 workers {best['env2']:.0f} steps/s (best)",
                highlight=False)
    finally:
        for env in envs.values():
            env.close()
    raw = best.get("raw")
    one, two = best["env1"], best["env2"]
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    report: dict[str, Any] = {
        "simulator": cfg.sim.name,
        "describe": factory.describe(options),
        "envs": cfg.envs,
        "steps": cfg.steps,
        "repeats": cfg.repeats,
        "raw_steps_per_s": raw,
        "env_steps_per_s_1_worker": one,
        "env_steps_per_s_2_workers": two,
        "ratio_1_worker_to_raw": (one / raw) if raw else None,
        "ratio_2_workers_to_1_worker": two / one,
        "raw_cpu_steps_per_s": best.get("raw_cpu"),
        "env_cpu_steps_per_s_1_worker": best["env1_cpu"],
        "ratio_1_worker_to_raw_cpu": (best["env1_cpu"] / best["raw_cpu"])
        if best.get("raw_cpu") else None,
        "env_cpu_steps_per_s_2_workers": best.get("env2_cpu"),
        "ratio_2_workers_to_1_worker_cpu": (best["env2_cpu"] / best["env1_cpu"])
        if best.get("env2_cpu") else None,
        "targets": {"ratio_1_worker_to_raw": TARGET_ONE_WORKER,
                    "ratio_2_workers_to_1_worker": TARGET_TWO_WORKERS},
        "ms_per_env_step_1_worker": 1000.0 / one,
        "startup_s": {f"{w}_worker{'s' if w > 1 else ''}": s for w, s in startup.items()},
        "control_dt": envs[1].control_dt if envs else None,
        "realtime_factor_1_worker": one * envs[1].control_dt if envs else None,
        "cpu_count": os.cpu_count(),
        "load_average_1min": load[0],
    }
    if raw is None:
        report["raw_note"] = f"the {cfg.sim.name} plugin has no raw_steps_per_s hook"
    return report


def _keep_best(best: dict[str, float], key: str, value: float) -> None:
    best[key] = max(best.get(key, 0.0), value)


def _env_rate(env: Any, actions: np.ndarray, seed: int, clock: Any = time.perf_counter
              ) -> float:
    env.reset(seed=seed)
    start = clock()
    for a in actions:
        env.step(a)
    return actions.shape[0] * env.num_envs / (clock() - start)


def _process_cpu(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` from ``/proc`` (Linux), else None."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _busiest_cpu_rate(env: Any, actions: np.ndarray, seed: int) -> float | None:
    """Steps per second if each worker and this process had a core of its own."""
    pids = list(env.worker_pids) if isinstance(env, WorkerProcesses) else []
    if not pids or _process_cpu(pids[0]) is None:
        return None
    env.reset(seed=seed)
    before = [_process_cpu(p) for p in pids]
    main = time.process_time()
    for a in actions:
        env.step(a)
    main = time.process_time() - main
    after = [_process_cpu(p) for p in pids]
    busiest = max([main] + [b - a for a, b in zip(before, after) if a is not None and b])
    return actions.shape[0] * env.num_envs / busiest if busiest > 0 else None


def _markdown(report: dict[str, Any]) -> str:
    def num(v: Any, fmt: str = ".0f") -> str:
        return "-" if v is None else format(v, fmt)

    return "\n".join([
        f"# benchmark sim: {report['simulator']} {report['describe']}",
        "",
        f"{report['envs']} environments, {report['steps']} control steps, best of "
        f"{report['repeats']}; load average {report['load_average_1min']:.2f} on "
        f"{report['cpu_count']} CPUs.",
        "",
        "| figure | steps/s | ratio | target |",
        "|---|---|---|---|",
        f"| raw loop | {num(report['raw_steps_per_s'])} | | |",
        f"| vector env, 1 worker | {num(report['env_steps_per_s_1_worker'])} | "
        f"{num(report['ratio_1_worker_to_raw'], '.2f')} of raw | >= {TARGET_ONE_WORKER} |",
        f"| vector env, 2 workers | {num(report['env_steps_per_s_2_workers'])} | "
        f"{num(report['ratio_2_workers_to_1_worker'], '.2f')} x 1 worker | "
        f">= {TARGET_TWO_WORKERS} |",
        f"| raw loop, CPU time | {num(report['raw_cpu_steps_per_s'])} | | |",
        f"| vector env, 1 worker, CPU time | {num(report['env_cpu_steps_per_s_1_worker'])} | "
        f"{num(report['ratio_1_worker_to_raw_cpu'], '.2f')} of raw | >= {TARGET_ONE_WORKER} |",
        f"| vector env, 2 workers, busiest CPU | "
        f"{num(report['env_cpu_steps_per_s_2_workers'])} | "
        f"{num(report['ratio_2_workers_to_1_worker_cpu'], '.2f')} x 1 worker | "
        f">= {TARGET_TWO_WORKERS} |",
    ])
