"""CPU microseconds of the core task's batched ``transition`` (reward, success, fall) per
environment step, against the simulator's raw physics step of the same copies.

The vector environment's wrapper cost beyond the raw loop is mostly this call (issue 15:
MuJoCo's env at 0.69-0.77 of its raw loop at 16 copies). Prints one JSON object.

    python examples/benchmarks/task_overhead.py [--sim mujoco] [--copies 16]
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from lookahead_cli import registry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim", default="mujoco", help="simulator plugin")
    parser.add_argument("--copies", type=int, default=16, help="rows per call")
    parser.add_argument("--calls", type=int, default=3000, help="timed calls")
    args = parser.parse_args()
    torch.set_num_threads(1)
    sim = registry.load("simulator", args.sim)
    task = sim.make_task(sim.Options())
    n, quat = args.copies, task.layout.slice("object_quat")
    state = torch.rand(n, task.layout.size)
    state[:, quat] = torch.tensor([0.0, 0.0, 0.0, 1.0])
    goal = torch.tensor([[0.0, 0.0, 0.3827, 0.9239]]).repeat(n, 1)
    action = torch.rand(n, task.action_size) * 2 - 1
    with torch.no_grad():
        for _ in range(100):
            task.transition(state, action, state, goal)
        start = time.process_time()
        for _ in range(args.calls):
            task.transition(state, action, state, goal)
        us = (time.process_time() - start) / args.calls * 1e6
    print(json.dumps({"sim": args.sim, "copies": n, "transition_cpu_us": round(us, 1)}))


if __name__ == "__main__":
    main()
