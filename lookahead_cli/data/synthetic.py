"""Synthetic systems with known dynamics, for tests and for checking a model end to end.

:class:`LinearSystem` steps ``x' = A x + B u`` on every state component except
``prev_action`` (which becomes ``u``) and ``object_quat`` (rotated by an angular velocity
that is linear in ``u``, then renormalised). A model that cannot fit it to near-zero
error has a bug.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..contracts import StateLayout
from .writer import TransitionWriter

#: A tiny layout with every component name of the hand's layout (2 joints, 2 actions).
TINY_LAYOUT = StateLayout((
    ("joint_pos", 2), ("joint_vel", 2), ("object_pos", 3), ("object_quat", 4),
    ("object_linvel", 3), ("prev_action", 2),
))
#: A tiny layout without an orientation: the system on it is exactly linear.
TINY_LINEAR_LAYOUT = StateLayout((
    ("joint_pos", 3), ("joint_vel", 3), ("object_pos", 2), ("prev_action", 3),
))


@dataclass
class LinearSystem:
    """Known dynamics on a state layout.

    Attributes:
        layout: the state layout.
        action_size: length of an action.
        a: ``[P, P]`` state matrix on the linear components (stable: spectral radius < 1).
        b: ``[P, action_size]`` input matrix.
        w: ``[3, action_size]`` map from the action to the object's angular velocity.
        dt: time step of the quaternion integration.
    """

    layout: StateLayout
    action_size: int
    a: np.ndarray
    b: np.ndarray
    w: np.ndarray
    dt: float = 1.0 / 60.0

    @classmethod
    def random(cls, layout: StateLayout, action_size: int, seed: int = 0) -> LinearSystem:
        """A random stable system (seeded)."""
        rng = np.random.default_rng(seed)
        p = len(cls.linear_index(layout))
        q, _ = np.linalg.qr(rng.normal(size=(p, p)))
        a = q @ np.diag(rng.uniform(0.6, 0.95, size=p)) @ q.T
        b = rng.normal(scale=0.3, size=(p, action_size))
        w = rng.normal(scale=3.0, size=(3, action_size))
        return cls(layout, action_size, a.astype(np.float64), b, w)

    @staticmethod
    def linear_index(layout: StateLayout) -> np.ndarray:
        """State indices stepped linearly (all but ``prev_action`` and ``object_quat``)."""
        idx: list[int] = []
        for name, s in layout.slices().items():
            if name not in ("prev_action", "object_quat"):
                idx.extend(range(s.start, s.stop))
        return np.array(idx, dtype=np.int64)

    def initial(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Random initial states ``[n, S]`` (unit quaternions, zero previous action)."""
        state = np.zeros((n, self.layout.size))
        state[:, self.linear_index(self.layout)] = rng.normal(size=(n, len(
            self.linear_index(self.layout))))
        if self.layout.has("object_quat"):
            q = rng.normal(size=(n, 4))
            state[:, self.layout.slice("object_quat")] = q / np.linalg.norm(q, axis=1,
                                                                            keepdims=True)
        return state.astype(np.float32)

    def step(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Next states ``[n, S]`` for states ``[n, S]`` and actions ``[n, A]``."""
        state = np.asarray(state, dtype=np.float64)
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        out = state.copy()
        idx = self.linear_index(self.layout)
        out[:, idx] = state[:, idx] @ self.a.T + action @ self.b.T
        if self.layout.has("object_quat"):
            qs = self.layout.slice("object_quat")
            out[:, qs] = _rotate(state[:, qs], action @ self.w.T, self.dt)
        if self.layout.has("prev_action"):
            out[:, self.layout.slice("prev_action")] = action
        return out.astype(np.float32)


def _rotate(q: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """``q`` (x, y, z, w) advanced by angular velocity ``omega`` for ``dt``, renormalised."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    ox, oy, oz = omega[:, 0], omega[:, 1], omega[:, 2]
    dq = 0.5 * np.stack([
        w * ox + y * oz - z * oy,
        w * oy + z * ox - x * oz,
        w * oz + x * oy - y * ox,
        -x * ox - y * oy - z * oz,
    ], axis=1)
    out = q + dt * dq
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def write_linear_dataset(path: Path, system: LinearSystem, steps: int, num_envs: int = 4,
                         seed: int = 0, max_episode_steps: int = 50,
                         p_terminate: float = 0.02, overwrite: bool = False,
                         attrs: dict[str, Any] | None = None, p_flip: float = 0.0) -> Path:
    """Roll ``system`` under uniform random actions and write it with the writer.

    Episodes end by the time limit (``truncated``) or at random (``terminated``, with
    probability ``p_terminate`` a step), and reset to a random initial state. With
    ``p_flip > 0`` the next quaternion's sign is flipped with that probability a step
    (the same rotation; PyBullet does this), and the system goes on from the flipped one.

    Returns:
        the written file.
    """
    rng = np.random.default_rng(seed)
    state = system.initial(rng, num_envs)
    age = np.zeros(num_envs, dtype=np.int64)
    info = {"simulator": "synthetic-linear", "sim_options": {"system": "linear"},
            "policy": "uniform-random", "policy_sha256": "", "seed": seed}
    info.update(attrs or {})
    with TransitionWriter(path, layout=system.layout, action_size=system.action_size,
                          goal_size=0, num_envs=num_envs, attrs=info,
                          overwrite=overwrite) as writer:
        for _ in range(steps):
            action = rng.uniform(-1, 1, size=(num_envs, system.action_size)).astype(np.float32)
            nxt = system.step(state, action)
            if p_flip > 0 and system.layout.has("object_quat"):
                flip = rng.random(num_envs) < p_flip
                nxt[flip, system.layout.slice("object_quat")] *= -1.0
            age += 1
            terminated = rng.random(num_envs) < p_terminate
            truncated = (age >= max_episode_steps) & ~terminated
            writer.add(state, action, nxt, np.zeros((num_envs, 0), np.float32),
                       -np.square(nxt).sum(1), terminated, truncated)
            done = terminated | truncated
            state = nxt.copy()
            if done.any():
                state[done] = system.initial(rng, int(done.sum()))
                age[done] = 0
    return Path(path)
