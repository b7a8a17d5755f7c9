"""MuJoCo as a transition function: the ``oracle`` dynamics plugin's simulator.

Each row gets its own ``MjData``, reset from scratch (``mj_resetData``: no warm start or
contact carried over) and set from the state alone: joint positions and velocities, the
object's pose and linear velocity (and angular velocity when the state holds it, else
zero), the servos' setpoints where the servo equation puts them for the state's joint
velocities, filtered or ramped tendon motors where they hold the fingers at their velocities. Then
the action's controls and one control step for all rows together
(``MuJoCoPhysics.step``), and the states read back with ``prev_action`` set to the
action (and ``command`` to the filtered command when the task filters actions). What the
state leaves out (the object's angular velocity in the paper's state, the servos' and
tendon motors' true positions, the solver's warm start) is where the oracle differs from
the environment it mimics.
"""

from __future__ import annotations

import mujoco
import numpy as np
from lookahead_rh8d.actuation import build_task, commands, write_action_tail

from .options import MuJoCoOptions
from .physics import MuJoCoPhysics, rotation_matrix, to_mujoco_quat
from .scene import build_model


class MuJoCoOracle:
    """Rows simulated side by side, each from its state alone.

    Args:
        options: the simulator options (object, actuation, physics).
    """

    def __init__(self, options: MuJoCoOptions) -> None:
        self.options = options
        self._scene = build_model(options)
        self._physics: MuJoCoPhysics | None = None
        self._task = build_task(options)
        self._lag = self._scene.servo_lag

    def _physics_for(self, rows: int) -> MuJoCoPhysics:
        if self._physics is None or len(self._physics.datas) < rows:
            if self._physics is not None:
                self._physics.close()
            self._physics = MuJoCoPhysics(self.options, rows, scene=self._scene)
        return self._physics

    def _set(self, physics: MuJoCoPhysics, i: int, row: np.ndarray) -> None:
        sc, m, d = physics.scene, physics.model, physics.datas[i]
        n = len(sc.qpos)
        mujoco.mj_resetData(m, d)
        d.qpos[sc.qpos] = row[:n]
        d.qvel[sc.dof] = row[n:2 * n]
        base, p, v = 2 * n, sc.obj_qpos, sc.obj_dof
        quat = row[base + 3:base + 7]
        quat = quat / (float(np.linalg.norm(quat)) or 1.0)
        d.qpos[p:p + 3] = row[base:base + 3]
        d.qpos[p + 3:p + 7] = to_mujoco_quat(quat)
        d.qvel[v:v + 3] = row[base + 7:base + 10]
        if physics.angular:  # the state's angular velocity is in the world frame
            d.qvel[v + 3:v + 6] = rotation_matrix(quat).T @ row[base + 10:base + 13]
        # the servo's setpoint is not in the state: take the one that holds the joint at
        # its velocity, kp (s - q) = kv qdot (a servo tracking its ramp, inertia aside;
        # s = q with the velocity feed-forward)
        k = physics.pos_local
        physics.setpoint[i] = np.clip(row[:n][k] + self._lag * row[n:2 * n][k],
                                      physics.lower[k], physics.upper[k])
        d.act[sc.servo_act] = physics.setpoint[i]
        # filtered or ramped tendon motors: where they hold the fingers at the state's
        # positions and velocities
        physics.hold_tendons(i, row[:n], row[n:2 * n])
        mujoco.mj_forward(m, d)

    def next_states(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Each row's next state after one control step from that row alone."""
        state = np.asarray(state, dtype=np.float64)
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        physics = self._physics_for(len(state))
        for i, row in enumerate(state):
            self._set(physics, i, row)
        out = np.empty(state.shape, dtype=np.float32)
        command = commands(self._task, state, action)
        physics.step(np.arange(len(state)), command, out)
        write_action_tail(self._task, out, action, command)
        return out

    def close(self) -> None:
        """Free the copies."""
        if self._physics is not None:
            self._physics.close()
            self._physics = None
