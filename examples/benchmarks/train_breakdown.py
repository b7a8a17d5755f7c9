"""Where a PPO training step's time goes on the learner's side (docs/training.md).

Runs ``lookahead benchmark train`` in this process with timers around the PPO runner's
parts, and prints the benchmark's JSON line followed by one JSON object of the timers:
for each part its total seconds, calls and milliseconds per call. The parts:

* ``step_wait``: waiting for the simulator's step (the workers' time as the learner sees it);
* ``start``: acting for a group of copies and sending its step (``act``: sampling the
  policy, ``step_async``: sending, ``normalize_obs``);
* ``finish``: taking a step back and storing it (``step_wait`` included, ``observe``);
* ``update``: one PPO update per iteration.

Run from the repository root, with any ``benchmark train`` flags::

    python examples/benchmarks/train_breakdown.py --object cube \\
        --set sim.options.num_workers=2 --steps 32768

The timers add a few microseconds a call; compare the parts of one run with each other.
"""

from __future__ import annotations

import json
import sys
import time
from collections import defaultdict
from typing import Any

import lookahead_ppo.algorithm as algorithm
import lookahead_ppo.modules as modules
import lookahead_ppo.runner as runner

from lookahead_cli import checks
from lookahead_cli.cli import run

TOTAL: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)


def timed(owner: Any, name: str, key: str) -> None:
    """Replace ``owner.name`` with a copy that adds its wall time to ``TOTAL[key]``."""
    inner = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            TOTAL[key] += time.perf_counter() - t
            CALLS[key] += 1

    setattr(owner, name, wrapper)


def main() -> None:
    for owner, name, key in (
        (runner.OnPolicyRunner, "_start", "start"),
        (runner.OnPolicyRunner, "_finish", "finish"),
        (runner.OnPolicyRunner, "_observe", "observe"),
        (algorithm.PPO, "act", "act"),
        (algorithm.PPO, "update", "update"),
        (modules.ActorCritic, "normalize_obs", "normalize_obs"),
        (checks.CheckedEnv, "step_async", "step_async"),
        (checks.CheckedEnv, "step_wait", "step_wait"),
    ):
        timed(owner, name, key)
    sys.argv = ["lookahead", "benchmark", "train", "--json", *sys.argv[1:]]
    try:
        run()
    except SystemExit as exc:
        if exc.code not in (0, None):
            raise
    parts = {k: {"seconds": round(TOTAL[k], 3), "calls": CALLS[k],
                 "ms_per_call": round(TOTAL[k] / CALLS[k] * 1e3, 4)}
             for k in sorted(TOTAL, key=TOTAL.get, reverse=True) if CALLS[k]}
    print(json.dumps({"parts": parts}))


if __name__ == "__main__":
    main()
