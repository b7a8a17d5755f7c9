"""How far a trained policy gets toward its first goal: near misses against slow turning.

Runs a run's policy (deterministic) for one episode per copy on the task's own goals (the
run's ``goal_mode``; the paper's uniform 3-D goals for ``any``) and follows the angle
between the object and its *first* goal (the task's goal metric, ``task.rotation_distance``)
until that goal is reached, the object falls or the episode ends. Prints one JSON object
and a table: the angle at the start and at each fifth of the episode (median and
quartiles, a reached goal counted as 0 from then on, a fallen copy left out from its
fall), the closest approach per copy, and the shares of copies that came within 0.1, 0.2,
0.3 and 0.5 rad. A policy that turns steadily but too slowly shows medians falling toward
the end without reaching 0.1; one that stalls short of the goal shows closest approaches
piled up just above the tolerance.

With ``--stage`` the goals are a frozen curriculum level instead (every goal of that
stage's family between ``--min-angle`` and ``--max-angle``, docs/training.md), e.g. the
``face_down`` goals a run trained on.

    python examples/benchmarks/goal_progress.py RUN [--checkpoint step_000019456000] \\
        [--num-envs 64] [--set task.goal_mode=vertical] \\
        [--stage face_down --min-angle 0.2 --max-angle 1.0]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import get_args

import numpy as np
import torch
from pydantic import ValidationError

from lookahead_cli import registry
from lookahead_cli.artifacts import load_run_checkpoint
from lookahead_cli.config import deep_merge, format_validation_error, nest, parse_set
from lookahead_cli.contracts import CurriculumEnv
from lookahead_cli.errors import UserError
from lookahead_cli.task.curriculum import GoalCurriculumOptions, Stage, face_up

FRACTIONS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
FLIPS = ("same", "quarter", "half")
WITHIN = (0.1, 0.2, 0.3, 0.5)


def flip_class(start: torch.Tensor, goal: torch.Tensor) -> np.ndarray:
    """0 where the same face of the object points up at ``start`` and ``goal``, 2 where
    the opposite one does (a half turn over), 1 otherwise (a quarter turn)."""
    a, b = face_up(start)[0], face_up(goal)[0]
    same = a == b
    opposite = (a // 2 == b // 2) & ~same
    return np.where(same.numpy(), 0, np.where(opposite.numpy(), 2, 1))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a train-policy run directory")
    parser.add_argument("--checkpoint", default="last",
                        help="checkpoint name under RUN/checkpoints (default: last)")
    parser.add_argument("--num-envs", type=int, default=32, help="copies (one episode each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stage", choices=list(get_args(Stage)), default=None,
                        help="goals from this curriculum stage, frozen (default: the task's)")
    parser.add_argument("--min-angle", type=float, default=0.2, metavar="RAD",
                        help="with --stage: the smallest goal angle")
    parser.add_argument("--max-angle", type=float, default=1.0, metavar="RAD",
                        help="with --stage: the largest goal angle")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a simulator option, e.g. task.goal_mode=vertical")
    args = parser.parse_args(argv)
    if args.num_envs < 1:
        parser.error("--num-envs must be at least 1")
    if args.stage is not None and not 0 <= args.min_angle < args.max_angle <= math.pi:
        parser.error("need 0 <= --min-angle < --max-angle <= pi")
    torch.set_num_threads(1)
    try:
        return _measure(args)
    except UserError as exc:
        parser.error(str(exc))


def _measure(args: argparse.Namespace) -> int:
    run = load_run_checkpoint(args.run, args.checkpoint, torch.device("cpu"))
    sim = registry.load("simulator", run.sim.name)
    try:
        options = dict(run.sim.options)
        for item in args.set:
            options = deep_merge(options, nest(*parse_set(item)))
        sim_options = sim.Options.model_validate(options)
    except ValidationError as exc:
        raise UserError(f"--set: {format_validation_error(exc)}") from exc
    task = sim.make_task(sim_options)
    steps = task.options.max_episode_steps
    tol = task.options.success_tolerance
    env = sim.make_env(sim_options, args.num_envs, args.seed)
    if args.stage is not None:
        if not isinstance(env, CurriculumEnv):
            env.close()
            raise UserError(f"simulator {run.sim.name!r} has no goal curriculum")
        # one stage, never promoted: every goal in the band for the whole measurement
        env.set_curriculum(GoalCurriculumOptions.frozen(args.stage, args.max_angle,
                                                        args.min_angle))
    angle = np.full((steps + 1, args.num_envs), np.nan)
    reached_at = np.full(args.num_envs, -1)
    fell_at = np.full(args.num_envs, -1)
    try:
        state, goal = env.reset(args.seed)
        first_goal = torch.from_numpy(goal).clone()
        qs = task.layout.slice("object_quat")
        flips = flip_class(torch.from_numpy(state)[:, qs], first_goal)
        angle[0] = task.rotation_distance(torch.from_numpy(state), first_goal).numpy()
        open_ = np.ones(args.num_envs, dtype=bool)  # still after the first goal
        for t in range(1, steps + 1):
            s, g = torch.from_numpy(state), torch.from_numpy(goal)
            with torch.no_grad():
                dist, _value = run.policy.distribution_and_value(task.observe(s, g))
            result = env.step(dist.mean.clamp(-1.0, 1.0).numpy())
            success = np.asarray(result.info["success"], dtype=bool)
            fallen = np.asarray(result.terminated, dtype=bool)
            ended = fallen | np.asarray(result.truncated, dtype=bool)
            after = np.where(ended[:, None], result.info["final_state"], result.state)
            now = task.rotation_distance(torch.from_numpy(after), first_goal).numpy()
            angle[t] = np.where(open_, now, np.nan)
            reached_at[open_ & success] = t
            fell_at[open_ & fallen & ~success] = t
            open_ &= ~(success | ended)
            state, goal = result.state, result.goal
            if not open_.any():
                break
    finally:
        env.close()
    # a reached goal stays at 0; a fallen copy is left out from its fall (NaN)
    for i in np.flatnonzero(reached_at >= 0):
        angle[reached_at[i]:, i] = 0.0
    closest = np.nanmin(np.where(np.isnan(angle), np.inf, angle), axis=0)
    rows = []
    for f in FRACTIONS:
        t = int(round(f * steps))
        a = angle[t][~np.isnan(angle[t])]
        q = np.percentile(a, [25, 50, 75]) if a.size else [np.nan] * 3
        rows.append({"time_fraction": f, "step": t, "copies": int(a.size),
                     "q25": float(q[0]), "median": float(q[1]), "q75": float(q[2])})
    report = {
        "run": str(args.run), "checkpoint": args.checkpoint, "copies": args.num_envs,
        "goals": args.stage or task.options.goal_mode,
        "episode_steps": steps, "tolerance": tol,
        "reached": int(np.sum(reached_at >= 0)), "fell": int(np.sum(fell_at >= 0)),
        "steps_to_reach_median": float(np.median(reached_at[reached_at >= 0]))
        if (reached_at >= 0).any() else None,
        "angle_over_time": rows,
        "closest_median": float(np.median(closest)),
        "within": {str(w): float(np.mean(closest <= w)) for w in WITHIN},
        "by_flip": [{"flip": name, "copies": int(np.sum(flips == k)),
                     "reached": int(np.sum((flips == k) & (reached_at >= 0))),
                     "closest_median": float(np.median(closest[flips == k]))
                     if (flips == k).any() else None}
                    for k, name in enumerate(FLIPS)],
    }
    print(json.dumps(report))
    print(f"first goal reached by {report['reached']} of {args.num_envs} copies, "
          f"{report['fell']} fell; tolerance {tol} rad")
    print("| time | copies | angle to goal q25 | median | q75 (rad) |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['time_fraction']:.1f} | {r['copies']} | {r['q25']:.2f} | "
              f"{r['median']:.2f} | {r['q75']:.2f} |")
    print("closest approach: median " f"{report['closest_median']:.2f} rad; within "
          + ", ".join(f"{w} rad {report['within'][str(w)]:.0%}" for w in WITHIN))
    print("| face down at the goal vs at the start | copies | reached | closest (median rad) |")
    print("|---|---|---|---|")
    for r in report["by_flip"]:
        c = "-" if r["closest_median"] is None else f"{r['closest_median']:.2f}"
        print(f"| {r['flip']} | {r['copies']} | {r['reached']} | {c} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
