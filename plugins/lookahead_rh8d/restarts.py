"""The archive of held, tilted states that training episodes may start from.

:class:`StateArchive` lives in the vector environment's own process and sees every
control step's true next states (``final_state``). A state qualifies when the object is
held (slow, near its spawn point) at least ``min_tilt`` off resting on a face of its
bounding box *on the palm*, optionally about an axis of one heading only. The tilt is
measured against the palm's normal, for this hand ``rot_z(adduction) rot_y(-flexion) z``
(positive flexion raises the palm's +x, fingertip, side; ``tests/sim/test_restarts.py``
checks it in both backends), so an object lying flat on a pitched palm does not count.
Up to ``add_per_step`` qualifying states a step join a ring of ``capacity`` states; the
workers are handed ``pool`` states each, redrawn every ``refresh_every`` steps, and start
a ``share`` of their episodes from one of them
(:meth:`~lookahead_rh8d.episodes.EnvBatch.set_restart_pool`).

The archive is part of the curriculum's checkpoint state (its rows as base64 float32),
so a resumed run starts from the states it had.
"""

from __future__ import annotations

import base64
from typing import Any

import numpy as np
import torch

from lookahead_cli.contracts import StateLayout
from lookahead_cli.errors import UserError
from lookahead_cli.task import quat
from lookahead_cli.task.curriculum import RestartOptions


def palm_normals(joint_pos: np.ndarray, adduction_index: int | None) -> np.ndarray:
    """The palm's unit normal (world frame) for joint positions ``[B, J]``: ``rot_z(a)
    rot_y(-f) z`` with ``f`` wrist flexion (the first actuated joint; positive flexion
    raises the palm's +x side) and ``a`` wrist adduction (0 when it is held)."""
    f = joint_pos[:, 0].astype(np.float64)
    a = (np.zeros_like(f) if adduction_index is None
         else joint_pos[:, adduction_index].astype(np.float64))
    sf = -np.sin(f)  # the flexion hinge's axis is the world's -y
    return np.stack([np.cos(a) * sf, np.sin(a) * sf, np.cos(f)], axis=1)


def _body_axes(quat_xyzw: np.ndarray) -> np.ndarray:
    """The object's body axes in the world frame, ``[B, 3 (axis), 3 (xyz)]``, from
    ``(x, y, z, w)`` quaternions ``[B, 4]`` (the core's :func:`quat.rotate`, as
    :func:`~lookahead_cli.task.curriculum.face_up` finds them)."""
    q = quat.normalize(torch.as_tensor(quat_xyzw, dtype=torch.float64))
    eye = torch.eye(3, dtype=torch.float64).expand(len(q), 3, 3)
    return quat.rotate(q[:, None, :].expand(len(q), 3, 4), eye).numpy()


def palm_tilt_and_axis(state: np.ndarray, layout: StateLayout,
                       adduction_index: int | None) -> tuple[np.ndarray, np.ndarray]:
    """How far (rad) the object is from resting on a face on the palm, per row ``[B]``
    (the angle between the palm's normal and the object's body axis nearest to it: 0
    lying flat, at most ``arccos(1/sqrt(3))``), and the unit axis ``[B, 3]`` (world
    frame) it is tilted about, ``normal x body axis`` (zero where it lies flat)."""
    normal = palm_normals(state[:, layout.slice("joint_pos")], adduction_index)
    axes = _body_axes(state[:, layout.slice("object_quat")])
    dots = np.einsum("bkj,bj->bk", axes, normal)
    nearest = np.abs(dots).argmax(axis=1)
    rows = np.arange(len(dots))
    tilt = np.arccos(np.clip(np.abs(dots[rows, nearest]), 0.0, 1.0))
    body = axes[rows, nearest] * np.sign(dots[rows, nearest])[:, None]
    axis = np.cross(normal, body)
    norm = np.linalg.norm(axis, axis=1, keepdims=True)
    return tilt, np.where(norm > 1e-9, axis / np.maximum(norm, 1e-12), 0.0)


def palm_tilt(state: np.ndarray, layout: StateLayout,
              adduction_index: int | None) -> np.ndarray:
    """The first half of :func:`palm_tilt_and_axis`: the tilt on the palm (rad) ``[B]``."""
    return palm_tilt_and_axis(state, layout, adduction_index)[0]


def heading_within(axis: np.ndarray, heading: float, spread: float) -> np.ndarray:
    """Whether each axis ``[B, 3]``'s heading in the horizontal plane lies within
    ``spread`` of ``heading`` or of the opposite heading (an axis and its negative tilt
    the object the two ways across the same line) ``[B]``."""
    angle = np.arctan2(axis[:, 1], axis[:, 0]) - heading
    off = np.abs((angle + np.pi / 2) % np.pi - np.pi / 2)  # distance to the line, [0, pi/2]
    return off <= spread


class StateArchive:
    """A ring of held, tilted states (see the module's docstring).

    Args:
        options: the restart settings.
        layout: the task's state layout.
        spawn: the object's spawn point (m), which ``max_distance`` is measured from.
        adduction_index: index of wrist adduction in ``joint_pos`` (``None``: held).
        seed: seed of the archive's own random draws.
    """

    def __init__(self, options: RestartOptions, layout: StateLayout, spawn: np.ndarray,
                 adduction_index: int | None, seed: int) -> None:
        self.options = options
        self.layout = layout
        self.spawn = np.asarray(spawn, dtype=np.float64)
        self.adduction_index = adduction_index
        self.rows = np.zeros((options.capacity, layout.size), dtype=np.float32)
        self.size = 0
        self._next = 0
        self.added = 0
        self._rng = np.random.default_rng(seed)

    def qualifies(self, state: np.ndarray) -> np.ndarray:
        """Which rows of ``state`` ``[B, S]`` may join the archive ``[B]`` (bool)."""
        o, lay = self.options, self.layout
        tilt, axis = palm_tilt_and_axis(state, lay, self.adduction_index)
        ok = tilt >= o.min_tilt
        if o.tilt_heading is not None:
            ok &= heading_within(axis, o.tilt_heading, o.tilt_heading_spread)
        ok &= np.linalg.norm(state[:, lay.slice("object_linvel")], axis=1) <= o.max_speed
        if lay.has("object_angvel"):
            ok &= (np.linalg.norm(state[:, lay.slice("object_angvel")], axis=1)
                   <= o.max_angular_speed)
        pos = state[:, lay.slice("object_pos")].astype(np.float64)
        ok &= np.linalg.norm(pos - self.spawn, axis=1) <= o.max_distance
        return ok

    def offer(self, state: np.ndarray, eligible: np.ndarray) -> int:
        """Add up to ``add_per_step`` of the qualifying rows among ``eligible``; returns
        how many joined."""
        rows = np.flatnonzero(eligible & self.qualifies(state))
        if len(rows) > self.options.add_per_step:
            rows = self._rng.choice(rows, self.options.add_per_step, replace=False)
        cap = self.options.capacity
        for r in rows:
            self.rows[self._next] = state[r]
            self._next = (self._next + 1) % cap
            self.size = min(self.size + 1, cap)
        self.added += len(rows)
        return len(rows)

    def draw(self, n: int) -> np.ndarray:
        """``n`` archived states drawn uniformly with replacement (``[0, S]`` when empty)."""
        if self.size == 0:
            return self.rows[:0].copy()
        return self.rows[self._rng.integers(0, self.size, n)].copy()

    def metrics(self) -> dict[str, float]:
        """The archive's size, states added so far and their mean palm tilt (rad)."""
        tilt = (float(palm_tilt(self.rows[:self.size], self.layout,
                                self.adduction_index).mean()) if self.size else float("nan"))
        return {"restart_archive_size": float(self.size),
                "restart_archive_added": float(self.added), "restart_archive_tilt": tilt}

    def state_dict(self) -> dict[str, Any]:
        """JSON-friendly state (the rows as base64 float32), for checkpoints."""
        data = base64.b64encode(np.ascontiguousarray(self.rows[:self.size]).tobytes())
        return {"size": self.size, "next": self._next, "added": self.added,
                "columns": self.layout.size, "rows": data.decode("ascii"),
                "rng": self._rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`'s output.

        Raises:
            UserError: the saved rows are unreadable or have another width than this
                task's states.
        """
        if int(state["columns"]) != self.layout.size:
            raise UserError(f"the restart archive holds {state['columns']}-value states; "
                            f"this task's have {self.layout.size}")
        try:
            rows = np.frombuffer(base64.b64decode(state["rows"], validate=True),
                                 dtype=np.float32).reshape(-1, self.layout.size)
        except ValueError as exc:  # binascii.Error is a ValueError
            raise UserError(f"the checkpoint's restart archive is unreadable: {exc}") from None
        rows = rows[: self.options.capacity]
        self.rows[:] = 0.0
        self.rows[:len(rows)] = rows
        self.size = len(rows)
        self._next = int(state["next"]) % self.options.capacity
        self.added = int(state["added"])
        self._rng.bit_generator.state = state["rng"]
