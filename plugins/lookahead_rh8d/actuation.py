"""How actions drive the hand, and the task built on it (no simulator imported here).

Fully actuated: one action per actuated joint, mapped linearly onto its limits.
Under-actuated (the real RH8D's actuators): wrist flexion and thumb abduction by
position, then one tendon each for the thumb, index and middle fingers and one shared
by the ring and little fingers.
"""

from __future__ import annotations

import numpy as np
import torch

from lookahead_cli.task.inhand import InHandTask

from . import rh8d
from .objects import resting_half_height
from .options import HandOptions

#: Position-controlled joints of the under-actuated hand, in action order.
UNDER_POSITION_JOINTS = ("wrist_flexion", "thumb_abduction")
#: Tendons of the under-actuated hand, in action order: thumb, index, middle, ring + little.
TENDONS: tuple[tuple[str, ...], ...] = (
    ("thumb_proximal", "thumb_middle", "thumb_distal"),
    ("index_proximal", "index_middle", "index_distal"),
    ("middle_proximal", "middle_middle", "middle_distal"),
    ("ring_proximal", "ring_middle", "ring_distal", "little_proximal", "little_middle",
     "little_distal"),
)


def under_joint_action() -> list[int]:
    """For each actuated joint (state order), the index of the action that drives it."""
    out = []
    for name in rh8d.ACTUATED_JOINTS:
        if name in UNDER_POSITION_JOINTS:
            out.append(UNDER_POSITION_JOINTS.index(name))
        else:
            out.append(len(UNDER_POSITION_JOINTS)
                       + next(t for t, joints in enumerate(TENDONS) if name in joints))
    return out


def spawn_point(options: HandOptions) -> tuple[float, float, float]:
    """Where the object rests on the level palm (m, world frame): its spawn point."""
    return (0.0, 0.0, resting_half_height(options.object, options.size))


def build_task(options: HandOptions) -> InHandTask:
    """The in-hand task of these options (no simulator started, no simulator imported)."""
    lower, upper = options.joint_limits
    spawn = spawn_point(options)
    if options.actuation == "full":
        return InHandTask(options.task, lower, upper, len(lower), spawn)
    return InHandTask(options.task, lower, upper, len(UNDER_POSITION_JOINTS) + len(TENDONS),
                      spawn, under_joint_action())


def commands(task: InHandTask, state: np.ndarray, action: np.ndarray) -> np.ndarray:
    """What the actuators follow for ``action`` (clipped) in ``state``: the action itself,
    or the task's filtered command (``action_mode: relative``, a target moving average);
    same dtype as ``action``."""
    a = np.clip(action, -1.0, 1.0)
    if not task.filters_actions:
        return a
    with torch.no_grad():
        c = task.command(torch.from_numpy(np.ascontiguousarray(state, dtype=a.dtype)),
                         torch.from_numpy(a))
    return c.numpy()


def write_action_tail(task: InHandTask, out: np.ndarray, action: np.ndarray,
                      command: np.ndarray) -> None:
    """Fill the parts of next-state rows ``out`` that the physics does not:
    ``prev_action`` (the action) and, with filtered actions, ``command``."""
    slices = task.layout.slices()
    out[:, slices["prev_action"]] = action
    if task.filters_actions:
        out[:, slices["command"]] = command
