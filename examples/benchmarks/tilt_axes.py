"""Which way a trained policy can tip the object: goals reached by tilt axis.

Runs a run's policy (deterministic) on a frozen curriculum level of tilt goals (stage
``roll``, scored ignoring the yaw, or ``tilt``, scored on the full rotation; every goal
``rot_u(d) * current`` with ``min_angle <= |d| <= max_angle`` about a horizontal axis
``u``) and files every goal by the direction the object has to tip, the heading of
``sign(d) * u`` in the world's horizontal plane (x from the wrist toward the fingertips,
y toward the little finger, the thumb on the -y side; a turn about +y tips the object's
top toward the fingertips, one about +x toward the thumb). Prints one JSON object with,
per sector of 45 degrees, the goals drawn, the share reached and the mean steps to
reach them, then a table. A policy that tips the object one way only (the wrist's pitch,
say) shows reached shares near zero in the other sectors.

    python examples/benchmarks/tilt_axes.py RUN [--checkpoint step_000006553600] \\
        [--stage roll] [--max-angle 1.2] [--min-angle 0.8] [--num-envs 16] [--steps 1200]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch

from lookahead_cli import registry
from lookahead_cli.artifacts import load_run_checkpoint
from lookahead_cli.contracts import CurriculumEnv
from lookahead_cli.errors import UserError
from lookahead_cli.task import quat
from lookahead_cli.task.curriculum import GoalCurriculumOptions

SECTORS = 8


def tip_heading(current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """Heading (rad, ``[-pi, pi)``) of the signed axis of the turn ``goal * conj(current)``
    in the horizontal plane: the direction about which the object has to tip."""
    axis, _angle = quat.to_axis_angle(quat.difference(goal, current))  # angle >= 0
    return torch.atan2(axis[..., 1], axis[..., 0])


def sector_of(heading: torch.Tensor) -> torch.Tensor:
    """Sector index ``0..7`` of headings, sector ``k`` centred on ``k * 45`` degrees."""
    width = 2.0 * math.pi / SECTORS
    return torch.remainder(torch.round(heading / width), SECTORS).long()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a train-policy run directory")
    parser.add_argument("--checkpoint", default="last",
                        help="checkpoint name under RUN/checkpoints (default: last)")
    parser.add_argument("--stage", choices=["roll", "tilt"], default="roll",
                        help="roll: scored ignoring the yaw; tilt: on the full rotation")
    parser.add_argument("--max-angle", type=float, default=1.0, metavar="RAD")
    parser.add_argument("--min-angle", type=float, default=0.6, metavar="RAD")
    parser.add_argument("--num-envs", type=int, default=16, help="copies")
    parser.add_argument("--steps", type=int, default=1200, help="control steps per copy")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if not 0 < args.min_angle < args.max_angle <= math.pi:
        parser.error("need 0 < --min-angle < --max-angle <= pi")
    torch.set_num_threads(1)
    try:
        return _measure(parser, args)
    except UserError as exc:
        parser.error(str(exc))


def _measure(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    run = load_run_checkpoint(args.run, args.checkpoint, torch.device("cpu"))
    sim = registry.load("simulator", run.sim.name)
    options = dict(run.sim.options)
    options["task"] = {**options.get("task", {}), "spawn_mode": "resting"}
    sim_options = sim.Options.model_validate(options)
    policy = run.policy
    task = sim.make_task(sim_options)
    qs = task.layout.slice("object_quat")
    env = sim.make_env(sim_options, args.num_envs, args.seed)
    if not isinstance(env, CurriculumEnv):
        parser.error(f"simulator {run.sim.name!r} has no goal curriculum")
    # one stage, never promoted: every goal in the band for the whole measurement
    env.set_curriculum(GoalCurriculumOptions.frozen(args.stage, args.max_angle, args.min_angle))
    drawn = np.zeros(SECTORS, dtype=int)
    reached = np.zeros(SECTORS, dtype=int)
    steps_to_reach = np.zeros(SECTORS)
    falls = 0
    try:
        state, goal = env.reset(args.seed)
        pending = sector_of(tip_heading(torch.from_numpy(state)[:, qs], torch.from_numpy(goal)))
        age = np.zeros(args.num_envs, dtype=int)
        for _ in range(args.steps):
            s, g = torch.from_numpy(state), torch.from_numpy(goal)
            with torch.no_grad():
                dist, _value = policy.distribution_and_value(task.observe(s, g))
            result = env.step(dist.mean.clamp(-1.0, 1.0).numpy())
            age += 1
            success = np.asarray(result.info["success"], dtype=bool)
            ended = np.asarray(result.terminated | result.truncated, dtype=bool)
            falls += int(np.sum(result.terminated))
            state, goal = result.state, result.goal
            fresh = sector_of(tip_heading(torch.from_numpy(state)[:, qs],
                                          torch.from_numpy(goal)))
            for i in np.flatnonzero(success | ended):
                k = int(pending[i])
                drawn[k] += 1
                if success[i]:
                    reached[k] += 1
                    steps_to_reach[k] += age[i]
                pending[i] = fresh[i]
                age[i] = 0
    finally:
        env.close()
    rows = []
    for k in range(SECTORS):
        rows.append({
            "heading_deg": k * 360 // SECTORS, "goals": int(drawn[k]),
            "reached_share": float(reached[k] / drawn[k]) if drawn[k] else math.nan,
            "steps_per_goal": float(steps_to_reach[k] / reached[k]) if reached[k] else math.nan,
        })
    print(json.dumps({"run": str(args.run), "checkpoint": args.checkpoint,
                      "stage": args.stage, "min_angle": args.min_angle,
                      "max_angle": args.max_angle, "copies": args.num_envs,
                      "steps": args.steps, "falls": falls, "sectors": rows}))
    print("| tip axis heading (deg) | goals | reached | steps to reach |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['heading_deg']} | {r['goals']} | {r['reached_share']:.2f} | "
              f"{r['steps_per_goal']:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
