"""How a trained policy turns the object: toward its goal, or back and forth.

Runs a run's policy (deterministic by default) on yaw goals (``goal_mode: vertical``,
resting spawns) and measures, per step, the object's turn about the vertical axis and
the signed yaw error to the goal before the step. Prints one JSON object:

* ``goals_per_window`` and ``falls_per_window``: over windows of ``--steps`` control
  steps (600 = one episode's length), per copy;
* ``turn_rate``: mean |yaw turned| per second (rad/s);
* ``directedness``: the share of the turning spent toward the goal,
  ``sum(turn * sign(error)) / sum(|turn|)``: 1 turns only toward the goal, 0 is a random
  walk, -1 turns away. A policy that earns its goals by agitating the object has a high
  ``turn_rate`` and a ``directedness`` near 0;
* ``mean_saturation`` and ``mean_excess``: the share of the policy's mean action
  components past the action bounds, and their mean distance beyond them (past +-1 the
  hand gets the bound whatever the noise, so that component no longer explores);
* ``near_goal_share``: the share of control steps the object spends near its goal but
  not at it (full rotation distance between the success tolerance and ``--near``
  rad). The per-step reward ``1 / (rot + eps)`` pays well there, so a policy that
  hovers near the goal instead of closing on it shows a large share;
  ``near_goal_steps_per_goal`` is the same count per goal reached;
* for goals about any axis (``--set goal_mode=any``), where yaw is only part of the
  turn: ``closing``, the share of the full rotation-distance change that closed on the
  goal, ``-sum(d rot) / sum(|d rot|)`` (1: every step closes, 0: undirected);
  ``tilt_share``, the share of steps the object is tilted more than ``--tilt`` rad off
  the nearest face-down pose (the angle between its most nearly vertical body axis and
  the vertical; 99% of uniform goals need such a hold); and ``face_changes_per_window``,
  how often it settles (within ``--tilt``) on another face than the one it last rested
  on: rolls over an edge, which half of uniform goals need;
* how much the hand agitates the object: ``object_angular_speed``, the mean |angular
  velocity| of the object (rad/s), ``angular_velocity_change``, the mean |change| of that
  velocity over one control step (rad/s; a step-to-step reversal shows as a change near
  twice the speed), and ``action_change``, the mean |a_t - a_(t-1)| per action component.
  With ``--hold`` the hand holds its first action for the whole measurement: the same
  figures for a still hand, the floor the physics gives;
* how each part of the hand moves, one entry per action component or joint in state
  order: ``action_sign_flips``, the share of steps on which that component of the
  action changes sign (a shaking component flips often, a held one never),
  ``joint_speed``, the mean |velocity| of each joint (rad/s), and ``joint_position_std``,
  the spread of each joint's angle (rad). A palm that vibrates shows a high speed on a
  small spread.

    python examples/benchmarks/turning.py RUN [--checkpoint step_000006553600] \\
        [--num-envs 8] [--steps 600] [--sample] [--hold] [--max-angle 1.0] [--set goal_mode=any]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch
import yaml

from lookahead_cli import registry
from lookahead_cli.artifacts import load_run_checkpoint
from lookahead_cli.contracts import CurriculumEnv
from lookahead_cli.errors import UserError
from lookahead_cli.task import quat
from lookahead_cli.task.curriculum import GoalCurriculumOptions, face_up


def _twist_z(q: torch.Tensor) -> torch.Tensor:
    """Signed angle (rad, wrapped) of the rotation part about the world z axis."""
    q = quat.canonical(q)
    return quat.wrap_angle(2.0 * torch.atan2(q[..., 2], q[..., 3]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a train-policy run directory")
    parser.add_argument("--checkpoint", default="last",
                        help="checkpoint name under RUN/checkpoints (default: last)")
    parser.add_argument("--num-envs", type=int, default=8, help="copies")
    parser.add_argument("--steps", type=int, default=600, help="control steps per copy")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sample", action="store_true", help="sample actions (default: mean)")
    parser.add_argument("--hold", action="store_true",
                        help="hold the policy's first action throughout (a still hand)")
    parser.add_argument("--max-angle", type=float, default=None, metavar="RAD",
                        help="draw each yaw goal within RAD of the object's yaw (a frozen "
                        "curriculum level; default: yaw goals at any angle)")
    parser.add_argument("--near", type=float, default=0.3, metavar="RAD",
                        help="upper edge of 'near the goal' for near_goal_share (rad)")
    parser.add_argument("--tilt", type=float, default=0.3, metavar="RAD",
                        help="tilt off the nearest face-down pose counted by tilt_share, "
                        "and within which a face counts as settled (rad)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="task option for this measurement, e.g. goal_mode=any")
    args = parser.parse_args(argv)
    if args.near <= 0:
        parser.error(f"--near must be above 0 rad, got {args.near}")
    if not 0 < args.tilt < math.pi / 4:
        parser.error(f"--tilt must be between 0 and pi/4 rad, got {args.tilt}")
    torch.set_num_threads(1)

    try:
        return _measure(parser, args)
    except UserError as exc:
        parser.error(str(exc))


def _measure(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    run = load_run_checkpoint(args.run, args.checkpoint, torch.device("cpu"))
    sim = registry.load("simulator", run.sim.name)
    options = dict(run.sim.options)
    task_options = {**options.get("task", {}), "goal_mode": "vertical", "spawn_mode": "resting"}
    for item in args.set:
        key, _, value = item.partition("=")
        task_options[key] = yaml.safe_load(value)
    options["task"] = task_options
    sim_options = sim.Options.model_validate(options)
    policy = run.policy
    task = sim.make_task(sim_options)
    qs = task.layout.slice("object_quat")
    ws = task.layout.slice("object_angvel") if task.layout.has("object_angvel") else None

    env = sim.make_env(sim_options, args.num_envs, args.seed)
    if args.max_angle is not None:
        if not isinstance(env, CurriculumEnv):
            parser.error(f"simulator {run.sim.name!r} has no goal curriculum")
        # one stage, never promoted: goals within max_angle for the whole measurement
        env.set_curriculum(GoalCurriculumOptions.frozen(
            "yaw", args.max_angle, min(0.2, args.max_angle / 2)))
    state, goal = env.reset(args.seed)
    turned = toward = excess = closed = changed = 0.0
    goals = falls = saturated = outputs = near = tilted = face_changes = 0
    spin = spin_change = action_change = 0.0
    changes = 0
    held = previous = None
    js, jv = task.layout.slice("joint_pos"), task.layout.slice("joint_vel")
    flips = torch.zeros(task.action_size, dtype=torch.float64)
    joint_speed = torch.zeros(js.stop - js.start, dtype=torch.float64)
    joint_sum = torch.zeros_like(joint_speed)
    joint_square = torch.zeros_like(joint_speed)
    restarted = torch.zeros(args.num_envs, dtype=torch.bool)
    settled, _ = face_up(torch.from_numpy(state)[:, qs].double())
    tolerance = float(sim_options.task.success_tolerance)
    try:
        for _ in range(args.steps):
            s, g = torch.from_numpy(state), torch.from_numpy(goal)
            with torch.no_grad():
                dist, _value = policy.distribution_and_value(task.observe(s, g))
                action = dist.sample() if args.sample else dist.mean
            if args.hold:
                held = action if held is None else held
                action = held
            # the policy's mean before the clamp: past +-1 the hand gets the bound
            past = (dist.mean.abs() - 1.0).clamp(min=0.0)
            saturated += int((past > 0).sum())
            excess += float(past.sum())
            outputs += past.numel()
            clipped = action.clamp(-1.0, 1.0)
            result = env.step(clipped.numpy())
            final = torch.from_numpy(result.info["final_state"])
            before = s[:, qs]
            after = final[:, qs]
            if ws is not None:
                spin += float(final[:, ws].norm(dim=1).sum())
                spin_change += float((final[:, ws] - s[:, ws]).norm(dim=1).sum())
            if previous is not None:  # not across an episode's end
                change = (clipped - previous).abs().mean(dim=1)[~restarted]
                action_change += float(change.sum())
                changes += int(change.numel())
                flipped = torch.sign(clipped) != torch.sign(previous)
                flips += flipped[~restarted].sum(dim=0).double()
            joint_speed += final[:, jv].abs().sum(dim=0).double()
            joint_sum += final[:, js].sum(dim=0).double()
            joint_square += final[:, js].double().square().sum(dim=0)
            previous, restarted = clipped, torch.zeros(args.num_envs, dtype=torch.bool)
            error = _twist_z(quat.difference(g, before))
            turn = _twist_z(quat.difference(after, before))
            rot = quat.rotation_distance(before, g)
            near += int(((rot > tolerance) & (rot <= args.near)).sum())
            step_rot = quat.rotation_distance(after, g) - rot
            closed -= float(step_rot.sum())
            changed += float(step_rot.abs().sum())
            face, tilt = face_up(after.double())
            tilted += int((tilt > args.tilt).sum())
            rolled = (tilt <= args.tilt) & (face != settled)
            face_changes += int(rolled.sum())
            settled = torch.where(tilt <= args.tilt, face, settled)
            turned += float(turn.abs().sum())
            toward += float((turn * torch.sign(error)).sum())
            goals += int(np.sum(result.info["success"]))
            falls += int(np.sum(result.terminated))
            state, goal = result.state, result.goal
            ended = torch.from_numpy(result.terminated | result.truncated)
            if bool(ended.any()):  # a new episode rests on its own face
                restarted = ended
                fresh, _ = face_up(torch.from_numpy(state)[:, qs].double())
                settled = torch.where(ended, fresh, settled)
    finally:
        env.close()
    windows = args.num_envs * args.steps / 600.0
    steps = args.num_envs * args.steps
    seconds = args.num_envs * args.steps * env.control_dt
    print(json.dumps({
        "run": str(args.run), "checkpoint": args.checkpoint,
        "deterministic": not args.sample, "goal_mode": task_options["goal_mode"],
        "max_angle": args.max_angle,
        "copies": args.num_envs, "steps": args.steps,
        "goals_per_window": goals / windows, "falls_per_window": falls / windows,
        "turn_rate": turned / seconds,
        "directedness": toward / turned if turned > 0 else math.nan,
        "mean_saturation": saturated / max(outputs, 1),
        "mean_excess": excess / max(outputs, 1),
        "near_goal_share": near / (args.num_envs * args.steps),
        "near_goal_steps_per_goal": near / goals if goals else math.nan,
        "closing": closed / changed if changed > 0 else math.nan,
        "tilt_share": tilted / (args.num_envs * args.steps),
        "face_changes_per_window": face_changes / windows,
        "hold": args.hold,
        "object_angular_speed": spin / steps if ws is not None else math.nan,
        "angular_velocity_change": spin_change / steps if ws is not None else math.nan,
        "action_change": action_change / changes if changes else math.nan,
        "action_sign_flips": (flips / max(changes, 1)).tolist(),
        "joint_speed": (joint_speed / steps).tolist(),
        "joint_position_std": (joint_square / steps - (joint_sum / steps).square())
        .clamp(min=0.0).sqrt().tolist(),
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
