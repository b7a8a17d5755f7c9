"""What the learner's work between two steps costs the simulator's workers (docs/training.md).

A trainer acts between two ``env.step`` calls; meanwhile the PyBullet workers wait. This
script steps the same vectorized environment with uniform random actions and, between
steps, has the calling process either do nothing, sleep, or compute (a pure-Python loop,
standing in for the learner's action sampling), for ``--gap-ms`` milliseconds. It prints
the rate of ``env.step`` alone (samples/s, the time between steps left out), the
workers' CPU seconds and the time the work between steps took (``between_ms``; the
compute is a fixed amount of work, so a slower caller shows there), once with workers
that block at once for the next command (``worker_spin_ms=0``) and once with workers
that poll for a while first (the default); with the latter also for clipped Gaussian
and zero actions, nothing between steps.

On the 2-core development VM, computing between steps slowed the next step by about 20%
with blocking workers, at unchanged worker CPU time, while sleeping did not: the two
workers of a step then no longer ran fully in parallel. Polling workers kept most of the
rate. Run from the repository root::

    python examples/benchmarks/worker_wakeup.py

It prints one JSON object; compare the rows of one run with each other.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from lookahead_pybullet.options import PyBulletOptions
from lookahead_pybullet.plugin import PyBulletSimulator


def worker_cpu_s(pids: list[int]) -> float:
    """User + system CPU seconds of the processes ``pids`` (Linux ``/proc``)."""
    ticks = 0
    for pid in pids:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        ticks += int(fields[11]) + int(fields[12])
    return ticks / os.sysconf("SC_CLK_TCK")


def calibrate(seconds: float) -> int:
    """Loop iterations of :func:`gap`'s compute that take ``seconds`` on an idle CPU."""
    n, t = 0, time.perf_counter()
    while time.perf_counter() - t < seconds:
        sum(range(100))
        n += 1
    return max(1, n)


def gap(kind: str, seconds: float, loops: int) -> None:
    if kind == "sleep":
        time.sleep(seconds)
    elif kind == "compute":  # a fixed amount of work: its time shows any slow-down too
        for _ in range(loops):
            sum(range(100))


def draw_actions(kind: str, shape: tuple[int, ...], seed: int) -> np.ndarray:
    """``uniform`` in [-1, 1], ``gaussian`` N(0, 1) clipped (an untrained policy), or ``zero``."""
    rng = np.random.default_rng(seed)
    if kind == "gaussian":
        return np.clip(rng.normal(0.0, 1.0, shape), -1, 1).astype(np.float32)
    if kind == "zero":
        return np.zeros(shape, dtype=np.float32)
    return rng.uniform(-1, 1, shape).astype(np.float32)


def measure(env, kind: str, gap_s: float, loops: int, steps: int, seed: int,
            action_kind: str = "uniform") -> dict:
    env.reset(seed=seed)
    actions = draw_actions(action_kind, (steps, env.num_envs, env.task.action_size), seed)
    cpu0, in_step, in_gap = worker_cpu_s(env.worker_pids), 0.0, 0.0
    for a in actions:
        t = time.perf_counter()
        if kind != "none":
            gap(kind, gap_s, loops)
        t1 = time.perf_counter()
        env.step(a)
        in_gap += t1 - t
        in_step += time.perf_counter() - t1
    return {"between_steps": kind, "actions": action_kind,
            "step_samples_per_s": round(steps * env.num_envs / in_step),
            "worker_cpu_s": round(worker_cpu_s(env.worker_pids) - cpu0, 2),
            "step_wall_s": round(in_step, 2), "between_ms": round(in_gap / steps * 1e3, 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=16, help="copies (default 16)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--steps", type=int, default=400, help="steps per row (default 400)")
    ap.add_argument("--gap-ms", type=float, default=2.0, help="work between steps (ms)")
    args = ap.parse_args()
    sim = PyBulletSimulator()
    loops = calibrate(args.gap_ms / 1e3)
    spin_default = PyBulletOptions().worker_spin_ms
    report: dict = {"num_envs": args.num_envs, "workers": args.workers,
                    "gap_ms": args.gap_ms, "cpus": os.cpu_count(), "rows": []}
    for spin in (0.0, spin_default):
        env = sim.make_env(PyBulletOptions(num_workers=args.workers, worker_spin_ms=spin),
                           args.num_envs, 0)
        try:
            for kind in ("none", "sleep", "compute"):
                row = measure(env, kind, args.gap_ms / 1e3, loops, args.steps, seed=1)
                report["rows"].append({"worker_spin_ms": spin, **row})
            if spin == spin_default:  # does what is simulated matter? (nothing between)
                for action_kind in ("gaussian", "zero"):
                    row = measure(env, "none", 0.0, loops, args.steps, 1, action_kind)
                    report["rows"].append({"worker_spin_ms": spin, **row})
        finally:
            env.close()
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
