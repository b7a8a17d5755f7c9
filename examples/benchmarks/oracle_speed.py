"""Milliseconds per imagined row of the ``oracle`` model, for each hand simulator.

Collects random-action transitions of the fully actuated cube, then times the
simulator's oracle (``make_oracle(options).next_states``) on all of them: one untimed
call (which builds the oracle's copies for that many rows, as a planner's first decision
does), then the best of ``--repeats`` timed calls. Prints one
line per backend and a JSON object at the end.

    python examples/benchmarks/oracle_speed.py [--rows 512]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from lookahead_cli import registry


def _transitions(sim, options, rows: int) -> tuple[np.ndarray, np.ndarray]:
    env = sim.make_env(options, 2, seed=0)
    rng = np.random.default_rng(0)
    state, _ = env.reset(0)
    states, actions = [], []
    while sum(len(s) for s in states) < rows:
        action = rng.uniform(-1, 1, (2, env.task.action_size)).astype(np.float32)
        states.append(state.copy())
        actions.append(action)
        state = env.step(action).state
    env.close()
    return np.concatenate(states)[:rows], np.concatenate(actions)[:rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=512, help="imagined rows timed")
    parser.add_argument("--repeats", type=int, default=3, help="timed calls (best kept)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    out = {}
    for name in ("pybullet", "mujoco"):
        sim = registry.load("simulator", name)
        options = sim.Options()
        state, action = _transitions(sim, options, args.rows)
        oracle = sim.make_oracle(options)
        oracle.next_states(state, action)  # warm up: builds its copies for this many rows
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            oracle.next_states(state, action)
            times.append(time.perf_counter() - t)
        ms = min(times) / len(state) * 1e3
        oracle.close()
        out[name] = {"ms_per_row": ms, "s_per_decision_N1024_H2": ms * 2048 / 1e3}
        print(f"{name}: {ms:.3f} ms per row; N=1024, H=2: {ms * 2.048:.2f} s a decision")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
