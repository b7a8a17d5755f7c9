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

import numpy as np
from lookahead_rh8d.actuation import build_task, commands, write_action_tail

from .options import MuJoCoOptions
from .physics import MuJoCoPhysics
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

    def _physics_for(self, rows: int) -> MuJoCoPhysics:
        if self._physics is None or len(self._physics.datas) < rows:
            if self._physics is not None:
                self._physics.close()
            self._physics = MuJoCoPhysics(self.options, rows, scene=self._scene)
        return self._physics

    def next_states(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Each row's next state after one control step from that row alone."""
        state = np.asarray(state, dtype=np.float64)
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        physics = self._physics_for(len(state))
        for i, row in enumerate(state):  # MuJoCoPhysics.load_state: what it sets
            physics.load_state(i, row)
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
