"""Speed figures of the MuJoCo simulator: a plain loop against the vector env.

:func:`raw_steps_per_s` builds the same model as the environment (same MJCF, object,
actuators and physics options) and times what one control step needs and nothing else:
the controls (the servos' ramped setpoint velocities, the tendon motor positions, the
velocity feed-forward when on), one ``mj_step`` of all substeps per copy, and the state
reads (``qpos``, ``qvel``, the servo setpoints). When an object falls it is put back on
the palm with plain writes, so the loop keeps simulating contacts as the environment
does. No episode logic, no reward, no goals, no state rows, no pipes.
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from .options import MuJoCoOptions
from .scene import build_model


def raw_steps_per_s(options: MuJoCoOptions, num_envs: int, actions: np.ndarray,
                    clock: Any = time.perf_counter) -> float:
    """Control steps per second of a plain MuJoCo loop over ``num_envs`` copies.

    Args:
        options: simulator options (object, actuation, physics).
        num_envs: copies, stepped one after the other in this process.
        actions: ``[steps, num_envs, action_size]`` actions in ``[-1, 1]``.
        clock: ``time.perf_counter`` (wall clock) or ``time.process_time`` (CPU time).
    """
    o = options
    scene = build_model(o)
    m = scene.model
    datas = [mujoco.MjData(m) for _ in range(num_envs)]
    lower, upper = map(np.asarray, o.joint_limits)
    pos = scene.servo_joints
    lo, hi = lower[pos], upper[pos]
    npos, dt, vstep = len(pos), o.control_dt, o.max_joint_velocity * o.control_dt
    p = scene.obj_qpos
    spawn = np.array([0.0, 0.0, scene.geometry.half_height + o.drop_height, 1.0, 0.0, 0.0,
                      0.0])
    for d in datas:
        d.qpos[p:p + 7] = spawn
        mujoco.mj_forward(m, d)
    act, syn, ff, nt = scene.servo_act, scene.synergy, scene.feedforward, scene.num_tendons
    rest, fall2 = scene.geometry.half_height, o.task.fall_distance ** 2
    step, n = mujoco.mj_step, o.substeps
    ctrl = np.zeros(m.nu)
    start = clock()
    for a_t in actions:
        for d, a in zip(datas, a_t):
            target = lo + (a[:npos] + 1.0) * 0.5 * (hi - lo)
            setpoint = d.act[act]
            ctrl[:npos] = np.clip(target - setpoint, -vstep, vstep) / dt
            if syn is not None:
                ctrl[npos:npos + nt] = syn.motor_positions((a[npos:] + 1.0) * 0.5)
            if len(ff):
                ctrl[ff] = ctrl[:npos]
            d.ctrl[:] = ctrl
            step(m, d, n)
            qpos = d.qpos.copy()
            d.qvel.copy()
            x, y, z = qpos[p:p + 3]
            if x * x + y * y + (z - rest) ** 2 >= fall2:
                d.qpos[p:p + 7] = spawn
                d.qvel[scene.obj_dof:scene.obj_dof + 6] = 0.0
    elapsed = clock() - start
    return actions.shape[0] * num_envs / elapsed
