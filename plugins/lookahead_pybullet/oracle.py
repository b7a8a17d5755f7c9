"""PyBullet as a transition function: the ``oracle`` dynamics plugin's simulator.

For each row the client is set from the state alone: joint positions and velocities,
the object's pose and linear velocity (and angular velocity when the state holds it;
else zero), with no contact left over from the row before (the object is moved away and
collision detection run, as at a reset). Then the action's motor targets, one control
step, and the state read back with ``prev_action`` set to the action (``command`` to
the filtered command when the task filters actions). What the state
leaves out (the object's angular velocity in the paper's state, PyBullet's contact
warm-start impulses) is where the oracle differs from the environment it mimics;
``fit-dynamics --dynamics oracle`` measures how much on held-out transitions.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb
from lookahead_rh8d.actuation import build_task, commands, write_action_tail

from .hand import FAR_AWAY, HandSim
from .options import PyBulletOptions


class PyBulletOracle:
    """One PyBullet client that simulates rows one at a time.

    Args:
        options: the simulator options (object, actuation, physics).
    """

    def __init__(self, options: PyBulletOptions) -> None:
        from .plugin import _builder

        physics = _builder(options)(1)
        self._physics = physics
        self.sim: HandSim = physics.sims[0]
        self._task = build_task(options)
        self._n = len(self.sim.joints)

    def _set(self, row: np.ndarray) -> None:
        sim, cid, n = self.sim, self.sim.cid, self._n
        for k, j in enumerate(sim.joints):
            pb.resetJointState(sim.hand, j, float(row[k]), float(row[n + k]),
                               physicsClientId=cid)
        base = 2 * n
        pos, quat, lin = row[base:base + 3], row[base + 3:base + 7], row[base + 7:base + 10]
        ang = row[base + 10:base + 13] if sim.angular else np.zeros(3)
        pb.resetBasePositionAndOrientation(sim.obj, FAR_AWAY, (0.0, 0.0, 0.0, 1.0),
                                           physicsClientId=cid)
        pb.performCollisionDetection(physicsClientId=cid)
        norm = float(np.linalg.norm(quat)) or 1.0
        pb.resetBasePositionAndOrientation(sim.obj, pos.tolist(), (quat / norm).tolist(),
                                           physicsClientId=cid)
        pb.resetBaseVelocity(sim.obj, lin.tolist(), ang.tolist(), physicsClientId=cid)

    def next_states(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Each row's next state after one control step from that row alone."""
        state = np.asarray(state, dtype=np.float64)
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        out = np.empty(state.shape, dtype=np.float32)
        command = commands(self._task, state, action)
        for i in range(len(state)):
            self._set(state[i])
            self.sim.apply(command[i])
            self.sim.simulate()
            self.sim.read(out[i])
        write_action_tail(self._task, out, action, command)
        return out

    def close(self) -> None:
        """Disconnect the client."""
        self._physics.close()

