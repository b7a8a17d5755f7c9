"""How many of the paper's goals a search through the simulator reaches, with no policy:
a ceiling, found by search, on what a hand can do on the task in this simulator.

Each of ``--episodes`` episodes starts from the simulator's own resting spawn with the
task's goals (uniform on SO(3) by default, the paper's), and runs the task's episode
(``max_episode_steps`` control steps, a new goal after each success, ended by a fall)
with a receding-horizon cross-entropy search in place of a policy: every ``--replan``
control steps, ``--population`` open-loop plans of ``--knots`` actions over ``--horizon``
steps (each knot held ``horizon / knots`` steps; the first round centred on the last
plan's remainder, or on holding the joints where they are) are rolled out through the
simulator's ``oracle`` from the true state, ``--iterations`` rounds keeping the
``--elites`` of lowest cost, and the best plan's first ``--replan`` steps are executed
through the same oracle. A plan's cost is its closest approach to the goal (rad) before
any fall, plus ``--position-weight`` times the farthest (m) the object strays from its
spawn point, plus one if it falls. The episodes run side by side (their candidates in
one oracle batch). Prints goals per episode with a 95% interval, falls, and one JSON
object.

The point is the comparison between hands, objects and goal families on the same search:
one the search reaches often is a learning problem for PPO; one it rarely reaches is
hard for this hand in this simulator, whatever the policy. A search is a lower bound on
what the hand can do (a better search may find more), not a proof of what it cannot.

    python examples/benchmarks/oracle_reach.py [--hands 17,18] [--object cube] \\
        [--episodes 8] [--steps 600] [--population 64] [--horizon 30] [--knots 3]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch

from lookahead_cli import registry
from lookahead_cli.contracts import TransitionOracle
from lookahead_cli.errors import UserError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from tilt_reach import hold_action  # noqa: E402  (the sibling benchmark's holding action)


def plan_costs(task, oracle, starts: np.ndarray, goals: np.ndarray, plans: np.ndarray,
               repeat: int, position_weight: float) -> np.ndarray:
    """Cost of each plan ``[E, P, K, A]`` from its episode's state ``starts[e]``: the
    closest approach to ``goals[e]`` before a fall, plus ``position_weight`` times the
    farthest the object strays from its spawn point (m), plus one where it falls."""
    e, p, k, a = plans.shape
    state = np.repeat(starts, p, axis=0)
    goal = torch.from_numpy(np.repeat(goals, p, axis=0))
    best = np.full(e * p, math.inf)
    stray = np.zeros(e * p)
    alive = np.ones(e * p, dtype=bool)
    flat = plans.reshape(e * p, k, a)
    for j in range(k):
        for _ in range(repeat):
            state = oracle.next_states(state, flat[:, j])
            s = torch.from_numpy(state)
            dist = task.rotation_distance(s, goal).numpy()
            alive &= ~task.fallen(s).numpy()
            best = np.where(alive, np.minimum(best, dist), best)
            stray = np.maximum(stray, task.goal_distance(s).numpy())
    cost = np.where(np.isfinite(best), best, math.pi) + (~alive) + position_weight * stray
    return cost.reshape(e, p)


def run_hand(sim, hand: int, args) -> dict:
    """The search's episodes on one hand; returns its row of the table."""
    options = sim.Options.model_validate({
        "object": args.object, "wrist_adduction": hand == 18,
        "task": {"spawn_mode": "resting", "include_angular_velocity": True,
                 "goal_mode": args.goal_mode, "max_episode_steps": args.steps}})
    task = sim.make_task(options)
    env = sim.make_env(options, args.episodes, args.seed)
    state, goal = env.reset(args.seed)
    env.close()
    oracle = sim.make_oracle(options)
    rng = np.random.default_rng(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    n, size = args.episodes, task.action_size
    repeat = max(1, args.horizon // args.knots)
    tol = task.options.success_tolerance
    qs = task.layout.slice("object_quat")
    mean = np.repeat(hold_action(task, state)[:, None], args.knots, axis=1)  # [E, K, A]
    goals = np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    t0 = time.perf_counter()
    step = 0
    while step < args.steps and alive.any():
        live = np.flatnonzero(alive)  # fallen episodes are over: plan for the rest
        m = mean[live]
        std = np.full_like(m, args.std)
        for _ in range(args.iterations):
            plans = np.clip(m[:, None] + std[:, None] * rng.standard_normal(
                (len(live), args.population, args.knots, size)), -1.0, 1.0).astype(np.float32)
            plans[:, 0] = np.clip(m, -1.0, 1.0)
            cost = plan_costs(task, oracle, state[live], goal[live], plans, repeat,
                              args.position_weight)
            order = np.argsort(cost, axis=1)[:, : args.elites]
            elite = np.take_along_axis(plans, order[:, :, None, None], axis=1)
            m = 0.2 * m + 0.8 * elite.mean(axis=1)
            std = np.maximum(0.2 * std + 0.8 * elite.std(axis=1), args.min_std)
        best = np.take_along_axis(plans, order[:, :1, None, None], axis=1)[:, 0]  # [L, K, A]
        over = np.zeros(len(live), dtype=bool)  # fell during this plan's steps
        for t in range(args.replan):
            if step >= args.steps:
                break
            state[live] = oracle.next_states(state[live], best[:, min(t // repeat, args.knots - 1)])
            s = torch.from_numpy(state[live])
            hit = task.success(s, torch.from_numpy(goal[live])).numpy() & ~over
            fell = task.fallen(s).numpy() & ~hit & ~over
            over |= fell
            goals[live] += hit
            for k in np.flatnonzero(hit):
                goal[live[k]] = task.sample_goal(s[k, qs], None, gen).numpy()
            alive[live[fell]] = False
            step += 1
        shift = min(args.knots, max(1, args.replan // repeat))
        mean[live] = np.concatenate([best[:, shift:], np.repeat(best[:, -1:], shift, axis=1)],
                                    axis=1)
        if args.verbose:
            print(f"  hand {hand} step {step}: goals {goals.tolist()} alive "
                  f"{int(alive.sum())}/{n} ({time.perf_counter() - t0:.0f} s)", flush=True)
    oracle.close()
    per = goals.astype(np.float64)
    half = 1.96 * per.std(ddof=1) / math.sqrt(n) if n > 1 else math.nan
    return {"hand": hand, "episodes": n, "goals": int(goals.sum()),
            "goals_per_episode": float(per.mean()), "ci95": [float(per.mean() - half),
                                                               float(per.mean() + half)],
            "falls": int((~alive).sum()), "per_episode": goals.tolist(),
            "seconds": round(time.perf_counter() - t0, 1), "tolerance": tol}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim", default="mujoco", help="simulator plugin with an oracle")
    parser.add_argument("--object", default="cube")
    parser.add_argument("--hands", default="17,18",
                        help="17: the paper's hand (wrist adduction fixed); 18: adduction actuated")
    parser.add_argument("--goal-mode", default="any", help="the task's goal_mode (any: uniform)")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--steps", type=int, default=600, help="control steps per episode")
    parser.add_argument("--horizon", type=int, default=30, help="control steps per plan")
    parser.add_argument("--knots", type=int, default=3, help="action knots per plan")
    parser.add_argument("--replan", type=int, default=10, help="control steps between plans")
    parser.add_argument("--population", type=int, default=64)
    parser.add_argument("--elites", type=int, default=8)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--std", type=float, default=0.5, help="initial action std")
    parser.add_argument("--min-std", type=float, default=0.05)
    parser.add_argument("--position-weight", type=float, default=10.0,
                        help="cost (rad) per metre the object strays from its spawn point")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--verbose", action="store_true", help="print progress per plan")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        sim = registry.load("simulator", args.sim)
    except UserError as exc:
        parser.error(str(exc))
    hands = [int(h) for h in args.hands.split(",")]
    if any(h not in (17, 18) for h in hands):
        parser.error("--hands from 17,18")
    if not 1 <= args.knots <= args.horizon or not 1 <= args.replan <= args.horizon:
        parser.error("need 1 <= --knots <= --horizon and 1 <= --replan <= --horizon")
    if min(args.episodes, args.iterations, args.elites, args.steps) < 1 \
            or args.population < args.elites:
        parser.error("need --episodes, --steps, --iterations, --elites >= 1 and "
                     "--population >= --elites")
    if not isinstance(sim, TransitionOracle):
        parser.error(f"simulator {args.sim!r} has no oracle (make_oracle) to search through")
    rows = []
    for hand in hands:
        row = run_hand(sim, hand, args)
        rows.append(row)
        print(f"hand {hand}: {row['goals_per_episode']:.2f} goals per episode "
              f"({row['ci95'][0]:.2f}, {row['ci95'][1]:.2f}), {row['goals']} goals, "
              f"{row['falls']} falls of {row['episodes']} ({row['seconds']} s)", flush=True)
    print("| hand | goals per episode (95% CI) | goals | falls | seconds |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['hand']} | {r['goals_per_episode']:.2f} ({r['ci95'][0]:.2f}, "
              f"{r['ci95'][1]:.2f}) | {r['goals']} | {r['falls']}/{r['episodes']} | "
              f"{r['seconds']} |")
    print(json.dumps({"args": vars(args), "results": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
