"""How exactly each simulator's ``oracle`` repeats its environment's step, with and
without the servos' setpoints in the state (task option ``include_setpoints``).

For each backend in ``--sims`` and each setting, ``--copies`` environment copies of the
fully actuated cube task (resting spawns, angular velocity in the state) step
``--steps`` random actions (uniform in [-1, 1], seeded); before every step the oracle
predicts the next state of every copy from its state row alone. Prints the mean
absolute one-step error per state component (the unit of each component), the largest
error of any value, and one JSON object.

On MuJoCo, whose servos ramp their setpoints (a memory the state lacks unless
``include_setpoints``), the error without them is the guess the oracle makes and with
them rounding; PyBullet's motors keep no setpoint, so both settings should agree.

    python examples/benchmarks/oracle_fidelity.py [--sims mujoco,pybullet] [--steps 40]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from lookahead_cli import registry
from lookahead_cli.contracts import TransitionOracle
from lookahead_cli.errors import UserError


def one_step_errors(sim, setpoints: bool, copies: int, steps: int, seed: int) -> dict:
    """Mean absolute one-step errors of ``sim``'s oracle per component, and the largest."""
    options = sim.Options.model_validate({"task": {
        "include_setpoints": setpoints, "include_angular_velocity": True,
        "spawn_mode": "resting"}})
    task = sim.make_task(options)
    env = sim.make_env(options, copies, seed)
    oracle = sim.make_oracle(options)
    rng = np.random.default_rng(seed)
    state, _ = env.reset(seed)
    errors = []
    try:
        for _ in range(steps):
            action = rng.uniform(-1.0, 1.0, (copies, task.action_size)).astype(np.float32)
            predicted = oracle.next_states(state, action)
            result = env.step(action)
            errors.append(np.abs(predicted - result.info["final_state"]))
            state = result.state
    finally:
        env.close()
        oracle.close()
    err = np.concatenate(errors)
    return {"components": {name: float(err[:, task.layout.slice(name)].mean())
                           for name in task.layout.names},
            "max": float(err.max()), "steps": steps, "copies": copies}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sims", default="mujoco,pybullet", help="simulator plugins")
    parser.add_argument("--copies", type=int, default=2)
    parser.add_argument("--steps", type=int, default=40, help="random-action steps")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if min(args.copies, args.steps) < 1:
        parser.error("need --copies and --steps >= 1")
    rows = []
    for name in args.sims.split(","):
        try:
            sim = registry.load("simulator", name)
        except UserError as exc:
            parser.error(str(exc))
        if not isinstance(sim, TransitionOracle):
            parser.error(f"simulator {name!r} has no oracle (make_oracle)")
        for setpoints in (False, True):
            row = {"sim": name, "include_setpoints": setpoints,
                   **one_step_errors(sim, setpoints, args.copies, args.steps, args.seed)}
            rows.append(row)
    names = list(rows[0]["components"])
    print("| sim | include_setpoints | " + " | ".join(names) + " | max |")
    print("|---|---|" + "---|" * (len(names) + 1))
    for r in rows:
        cells = " | ".join(f"{r['components'].get(n, float('nan')):.4f}" for n in names)
        print(f"| {r['sim']} | {r['include_setpoints']} | {cells} | {r['max']:.2e} |")
    print(json.dumps({"args": vars(args), "results": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
