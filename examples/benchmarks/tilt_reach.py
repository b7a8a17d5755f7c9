"""What the hand can do at all: tilts of a resting object reached by a sampling search
through the simulator, with no policy.

For each of ``--starts`` resting spawns (the simulator's own ``reset``) and each tilt
``rot_u(+-angle) * current`` about a world horizontal axis ``u`` (``x``: from the wrist
toward the fingertips, a tip toward the thumb or the little finger; ``y``: the wrist's
flexion axis, a tip toward the fingertips or the wrist), a cross-entropy search over
open-loop action sequences (``--knots`` knots held for ``--horizon / --knots`` control
steps each, starting from the action that holds the joints where they are) rolls each
candidate out through the simulator's ``oracle`` (``make_oracle``: each row simulated
from its state) and keeps the ``--elites`` whose closest approach to the goal before any
fall is smallest. A goal counts as reached when that approach is within the task's
``success_tolerance`` (the task's own success test, met at one step). Prints a table per
hand and axis, and one JSON object.

The point is the comparison: a goal family the search reaches on one hand and not on the
other is a motion the hand (in this simulator) cannot make, not one a policy failed to
learn; one the search reaches on both is a learning problem.

    python examples/benchmarks/tilt_reach.py [--hands 17,18] [--axes x,y] \\
        [--angles 0.3,0.6] [--starts 4] [--population 256] [--iterations 6]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
import torch

from lookahead_cli import registry
from lookahead_cli.contracts import TransitionOracle
from lookahead_cli.errors import UserError
from lookahead_cli.task import quat

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0)}


def add_search_arguments(parser: argparse.ArgumentParser, *, horizon: int, knots: int,
                         population: int, elites: int, iterations: int) -> None:
    """The options both search benchmarks share (``--sim`` to ``--hands``, the plan's
    sizes, ``--std``, ``--min-std``, ``--seed``), with each one's defaults."""
    parser.add_argument("--sim", default="mujoco", help="simulator plugin with an oracle")
    parser.add_argument("--object", default="cube")
    parser.add_argument("--hands", default="17,18",
                        help="17: the paper's hand (wrist adduction fixed); 18: adduction actuated")
    parser.add_argument("--horizon", type=int, default=horizon, help="control steps per plan")
    parser.add_argument("--knots", type=int, default=knots, help="action knots per plan")
    parser.add_argument("--population", type=int, default=population)
    parser.add_argument("--elites", type=int, default=elites)
    parser.add_argument("--iterations", type=int, default=iterations)
    parser.add_argument("--std", type=float, default=0.5, help="initial action std")
    parser.add_argument("--min-std", type=float, default=0.05)
    parser.add_argument("--seed", type=int, default=0)


def hold_action(task, state: np.ndarray) -> np.ndarray:
    """The action whose joint targets are the state's joint positions (clipped)."""
    q = torch.from_numpy(state[:, task.layout.slice("joint_pos")].astype(np.float32))
    lo = task.joint_targets(-torch.ones(1, task.action_size))
    hi = task.joint_targets(torch.ones(1, task.action_size))
    return ((2.0 * (q - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0)).numpy()


def rollout_cost(task, oracle, start: np.ndarray, goal: np.ndarray,
                 plans: np.ndarray, repeat: int) -> tuple[np.ndarray, np.ndarray]:
    """Closest approach to ``goal`` before a fall for each plan ``[P, K, A]`` (and the
    approach itself); a plan whose object falls before its closest approach costs 1 more."""
    rows = len(plans)
    state = np.repeat(start[None], rows, axis=0)
    g = torch.from_numpy(np.repeat(goal[None], rows, axis=0))
    best = np.full(rows, math.inf)
    alive = np.ones(rows, dtype=bool)
    for k in range(plans.shape[1]):
        for _ in range(repeat):
            state = oracle.next_states(state, plans[:, k])
            s = torch.from_numpy(state)
            dist = task.rotation_distance(s, g).numpy()
            alive &= ~task.fallen(s).numpy()
            best = np.where(alive, np.minimum(best, dist), best)
    cost = best + (~alive & (best > task.options.success_tolerance))
    return cost, best


def search(task, oracle, start: np.ndarray, goal: np.ndarray, args) -> float:
    """The smallest closest approach a cross-entropy search finds (rad)."""
    rng = np.random.default_rng(args.seed)
    size = task.action_size
    mean = np.repeat(hold_action(task, start[None]), args.knots, axis=0)  # [K, A]
    std = np.full_like(mean, args.std)
    repeat = max(1, args.horizon // args.knots)
    found = math.inf
    for _ in range(args.iterations):
        plans = np.clip(mean + std * rng.standard_normal((args.population, args.knots, size)),
                        -1.0, 1.0).astype(np.float32)
        plans[0] = np.clip(mean, -1.0, 1.0)
        cost, best = rollout_cost(task, oracle, start, goal, plans, repeat)
        found = min(found, float(best[np.argmin(cost)]))
        if found <= task.options.success_tolerance:
            break
        elite = plans[np.argsort(cost)[:args.elites]]
        mean = 0.2 * mean + 0.8 * elite.mean(axis=0)
        std = np.maximum(0.2 * std + 0.8 * elite.std(axis=0), args.min_std)
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_search_arguments(parser, horizon=60, knots=6, population=256, elites=16,
                         iterations=6)
    parser.add_argument("--axes", default="x,y", help="world tilt axes, from x and y")
    parser.add_argument("--angles", default="0.3,0.6", help="tilt angles (rad)")
    parser.add_argument("--starts", type=int, default=4, help="resting spawns per family")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        sim = registry.load("simulator", args.sim)
    except UserError as exc:
        parser.error(str(exc))
    hands = [int(h) for h in args.hands.split(",")]
    axes = args.axes.split(",")
    angles = [float(a) for a in args.angles.split(",")]
    if any(h not in (17, 18) for h in hands) or any(a not in AXES for a in axes):
        parser.error("--hands from 17,18; --axes from x,y")
    if not all(0.0 < a <= math.pi for a in angles):
        parser.error("--angles must lie in (0, pi]")
    if min(args.starts, args.iterations, args.elites) < 1 or args.population < args.elites:
        parser.error("need --starts, --iterations, --elites >= 1 and --population >= --elites")
    if not 1 <= args.knots <= args.horizon:
        parser.error("need 1 <= --knots <= --horizon")
    if not isinstance(sim, TransitionOracle):
        parser.error(f"simulator {args.sim!r} has no oracle (make_oracle) to search through")
    results = []
    for hand in hands:
        options = sim.Options.model_validate({
            "object": args.object, "wrist_adduction": hand == 18,
            "task": {"spawn_mode": "resting", "include_angular_velocity": True}})
        task = sim.make_task(options)
        env = sim.make_env(options, args.starts, args.seed)
        starts, _goal = env.reset(args.seed)
        env.close()
        oracle = sim.make_oracle(options)
        qs = task.layout.slice("object_quat")
        for axis in axes:
            for angle in angles:
                t0 = time.perf_counter()
                approaches = []
                for i, start in enumerate(starts):
                    sign = 1.0 if i % 2 == 0 else -1.0
                    turn = quat.from_axis_angle(torch.tensor([AXES[axis]]),
                                                torch.tensor([sign * angle]))
                    goal = quat.multiply(turn, torch.from_numpy(start[None, qs].astype(np.float32)))
                    approaches.append(search(task, oracle, start, goal[0].numpy(), args))
                a = np.asarray(approaches)
                row = {"hand": hand, "axis": axis, "angle": angle, "goals": len(a),
                       "reached": int(np.sum(a <= task.options.success_tolerance)),
                       "closest_mean": float(a.mean()), "closest": a.round(3).tolist(),
                       "seconds": round(time.perf_counter() - t0, 1)}
                results.append(row)
                print(f"hand {hand}, tilt about {axis} by {angle} rad: reached "
                      f"{row['reached']}/{row['goals']}, closest approach "
                      f"{row['closest_mean']:.3f} rad on average ({row['seconds']} s)",
                      flush=True)
        oracle.close()
    print("| hand | tilt axis | angle (rad) | reached | mean closest approach (rad) |")
    print("|---|---|---|---|---|")
    for r in results:
        print(f"| {r['hand']} | {r['axis']} | {r['angle']} | {r['reached']}/{r['goals']} | "
              f"{r['closest_mean']:.3f} |")
    print(json.dumps({"args": vars(args), "results": results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
