"""Where a planning decision's time goes, and what two levers buy (docs/planning.md).

Beside ``lookahead benchmark planner`` (milliseconds against a matmul roofline), this
script measures, for one decision of the Model-Based Lookahead planner on trained
networks and one CPU thread:

* ``ops``: the share of each torch operator in the decision's CPU time (torch profiler);
* ``compile``: the decision in eager mode and with the planner's rollout function under
  ``torch.compile`` (inductor), in float32 and in bf16 autocast, with the compile time;
* ``elu``: torch's ELU against ``exp`` on a ``[N, 256]`` tensor (the policy's activation).

Run from the repository root::

    python examples/benchmarks/planner_levers.py \\
        --policy-run examples/pretrained/cube-full/policy \\
        --dynamics-run examples/pretrained/cube-full/dynamics

It prints one JSON object. Timings vary with the load of the machine; compare the rows
of one run with each other.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch
from torch.profiler import profile

from lookahead_cli.artifacts import load_dynamics_run, load_policy_run
from lookahead_cli.commands.bench_planner import decision_inputs
from lookahead_cli.config import load_choice
from lookahead_cli.errors import UserError
from lookahead_cli.planning.bench import time_ms
from lookahead_cli.planning.lookahead import LookaheadPlanner
from lookahead_cli.planning.plugin import PPO_GAMMA


def planner(task, policy, dynamics, n: int, h: int, autocast: str) -> LookaheadPlanner:
    return LookaheadPlanner(task, policy, dynamics, horizon=h, trajectories=n, elites=2,
                            gamma=PPO_GAMMA, bootstrap="after_horizon", autocast=autocast,
                            device=torch.device("cpu"), seed=0)


def op_shares(plan, state, goal, calls: int = 20, top: int = 8) -> list[dict]:
    for _ in range(3):
        plan.plan(state, goal)
    with profile() as prof:
        for _ in range(calls):
            plan.plan(state, goal)
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events) or 1.0
    ranked = sorted(events, key=lambda e: e.self_cpu_time_total, reverse=True)[:top]
    return [{"op": e.key, "share": round(e.self_cpu_time_total / total, 3),
             "ms_per_decision": round(e.self_cpu_time_total / 1e3 / calls, 3)}
            for e in ranked]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy-run", type=Path, required=True, help="train-policy run")
    ap.add_argument("--dynamics-run", type=Path, required=True, help="fit-dynamics run")
    ap.add_argument("--trajectories", type=int, default=1024, help="N (default 1024)")
    ap.add_argument("--horizon", type=int, default=2, help="H (default 2)")
    ap.add_argument("--min-time-s", type=float, default=1.0, help="time each row this long")
    args = ap.parse_args()

    torch.set_num_threads(1)
    device = torch.device("cpu")
    prun = load_policy_run(args.policy_run, device)
    drun = load_dynamics_run(args.dynamics_run, device)
    _entry, factory, options = load_choice(prun.sim, prefix="sim")
    task = factory.make_task(options)
    state, goal = decision_inputs(task, 1, device)  # the same state `benchmark planner` times
    n, h = args.trajectories, args.horizon

    report: dict = {"trajectories": n, "horizon": h, "threads": 1, "torch": torch.__version__,
                    "cpu_capability": torch.backends.cpu.get_cpu_capability()}
    report["ops"] = op_shares(planner(task, prun.policy, drun.model, n, h, "none"), state, goal)
    rows = []
    for mode in ("none", "bf16"):
        plan = planner(task, prun.policy, drun.model, n, h, mode)
        eager = time_ms(lambda p=plan: p.plan(state, goal), args.min_time_s)
        started = time.perf_counter()
        plan.rollout._evaluate = torch.compile(plan.rollout._evaluate)  # the whole rollout
        plan.plan(state, goal)
        plan.plan(state, goal)
        compile_s = time.perf_counter() - started
        compiled = time_ms(lambda p=plan: p.plan(state, goal), args.min_time_s)
        rows.append({"autocast": mode, "eager_ms": round(eager, 2),
                     "compiled_ms": round(compiled, 2), "compile_s": round(compile_s, 1)})
    report["compile"] = rows
    x = torch.randn(n, 256)
    report["elu"] = {"shape": [n, 256],
                     "elu_ms": round(time_ms(lambda: torch.nn.functional.elu(x), 0.3), 3),
                     "exp_ms": round(time_ms(lambda: torch.exp(x), 0.3), 3)}
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    try:
        main()
    except UserError as exc:  # a missing or wrong run directory: one line, exit 2
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
