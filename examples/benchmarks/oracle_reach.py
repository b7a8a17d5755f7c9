"""How many of the paper's goals a search through the simulator reaches, with no policy:
a ceiling, found by search, on what a hand can do on the task in this simulator.

Each of ``--episodes`` episodes starts from the simulator's own resting spawn with the
task's goals (uniform on SO(3) by default, the paper's), and runs the task's episode
(``max_episode_steps`` control steps, a new goal after each success, ended by a fall)
with the ``cem`` planner (``lookahead_cli/planning/cem.py``) in place of a policy,
planning through the ``oracle`` dynamics plugin (the simulator itself, from the true
state, which holds the servos' setpoints, ``include_setpoints``, so that on MuJoCo the
oracle steps exactly as the environment): every ``--replan`` control steps,
``--population`` open-loop plans of ``--knots`` actions over ``--horizon`` steps
(each knot held ``horizon / knots`` steps; the first round centred on the last plan's
remainder, or at an episode's start on the state's ``prev_action``, the action holding
the reset pose), ``--iterations`` rounds
keeping the ``--elites`` of lowest cost, the planner's ``score: reach``: a plan's
closest approach to the goal (rad) before any fall, plus ``--position-weight`` times
the farthest (m) the object strays from its spawn point, plus one if it falls. The best
plan's actions are executed through the same oracle. The episodes run side by side
(their candidates in one oracle batch). Prints goals per episode with a 95% interval,
falls, and one JSON object.

The point is the comparison between hands, objects and goal families on the same search:
one the search reaches often is a learning problem for PPO; one it rarely reaches is
hard for this hand in this simulator, whatever the policy. A search is a lower bound on
what the hand can do (a better search may find more), not a proof of what it cannot.
The same search as a teacher is ``lookahead collect --dynamics-run ORACLE --set
planner.name=cem --set planner.options.score=reach`` (docs/training.md).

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
from lookahead_cli.planning.cem import CEMPlanner

sys.path.insert(0, str(Path(__file__).resolve().parent))
from tilt_reach import add_search_arguments  # noqa: E402  (the sibling benchmark's options)


def run_hand(sim, hand: int, args) -> dict:
    """The search's episodes on one hand; returns its row of the table."""
    options = sim.Options.model_validate({
        "object": args.object, "wrist_adduction": hand == 18,
        "task": {"spawn_mode": "resting", "include_angular_velocity": True,
                 "include_setpoints": True,
                 "goal_mode": args.goal_mode, "max_episode_steps": args.steps}})
    task = sim.make_task(options)
    env = sim.make_env(options, args.episodes, args.seed)
    state, goal = env.reset(args.seed)
    env.close()
    oracle_plugin = registry.load("dynamics", "oracle")
    cpu = torch.device("cpu")
    model = oracle_plugin.create(task.layout, task.action_size, oracle_plugin.Options(
        simulator=args.sim, sim_options=options.model_dump()), cpu)
    planner = CEMPlanner(
        task, None, model, horizon=args.horizon, knots=args.knots,
        population=args.population, elites=args.elites, iterations=args.iterations,
        init_std=args.std, min_std=args.min_std, smoothing=0.2, replan_every=args.replan,
        init="last_action", gamma=1.0, bootstrap="none", device=cpu, seed=args.seed,
        score="reach", position_weight=args.position_weight)
    gen = torch.Generator().manual_seed(args.seed)
    n = args.episodes
    tol = task.options.success_tolerance
    qs = task.layout.slice("object_quat")
    s, g = torch.from_numpy(state), torch.from_numpy(goal)
    goals = np.zeros(n, dtype=np.int64)
    alive = torch.ones(n, dtype=torch.bool)
    t0 = time.perf_counter()
    for step in range(args.steps):
        live = torch.nonzero(alive).flatten()  # fallen episodes are over
        if len(live) == 0:
            break
        # a fall changes the batch: the planner then searches afresh for every row left
        action = planner.plan(s[live], g[live])
        s[live] = model.predict(s[live], action)
        hit = task.success(s[live], g[live])
        fell = task.fallen(s[live]) & ~hit
        for k in torch.nonzero(hit).flatten().tolist():
            row = int(live[k])
            goals[row] += 1
            g[row] = task.sample_goal(s[row, qs], None, gen)
        alive[live[fell]] = False
        if args.verbose and (step + 1) % args.replan == 0:
            print(f"  hand {hand} step {step + 1}: goals {goals.tolist()} alive "
                  f"{int(alive.sum())}/{n} ({time.perf_counter() - t0:.0f} s)", flush=True)
    model.close()
    per = goals.astype(np.float64)
    half = 1.96 * per.std(ddof=1) / math.sqrt(n) if n > 1 else math.nan
    return {"hand": hand, "episodes": n, "goals": int(goals.sum()),
            "goals_per_episode": float(per.mean()), "ci95": [float(per.mean() - half),
                                                               float(per.mean() + half)],
            "falls": int((~alive).sum()), "per_episode": goals.tolist(),
            "seconds": round(time.perf_counter() - t0, 1), "tolerance": tol}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_search_arguments(parser, horizon=30, knots=3, population=64, elites=8, iterations=3)
    parser.add_argument("--goal-mode", default="any", help="the task's goal_mode (any: uniform)")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--steps", type=int, default=600, help="control steps per episode")
    parser.add_argument("--replan", type=int, default=10, help="control steps between plans")
    parser.add_argument("--position-weight", type=float, default=10.0,
                        help="cost (rad) per metre the object strays from its spawn point")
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
    if not 1 <= args.knots <= args.horizon or args.horizon % args.knots \
            or not 1 <= args.replan <= args.horizon:
        parser.error("need --knots dividing --horizon and 1 <= --replan <= --horizon")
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
