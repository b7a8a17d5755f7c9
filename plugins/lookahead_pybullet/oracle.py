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
from lookahead_rh8d.actuation import build_task, commands, write_action_tail

from .hand import HandSim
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

    def next_states(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Each row's next state after one control step from that row alone."""
        state = np.asarray(state, dtype=np.float64)
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        out = np.empty(state.shape, dtype=np.float32)
        command = commands(self._task, state, action)
        for i in range(len(state)):
            self.sim.load_state(state[i])
            self.sim.apply(command[i])
            self.sim.simulate()
            self.sim.read(out[i])
        write_action_tail(self._task, out, action, command)
        return out

    def close(self) -> None:
        """Disconnect the client."""
        self._physics.close()

