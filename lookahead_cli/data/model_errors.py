"""Errors of a dynamics model on a dataset split: the paper's table, and open loop.

Definitions (used in every report):

* ``rmse``: root mean squared error over every value of every predicted component,
  in the state's own units, i.e. every state value except ``prev_action`` (the next
  state's ``prev_action`` is the action itself, so it has no error).
* ``mae[component]``: mean absolute error of each component's values, in its unit
  (:data:`UNITS`). For ``object_quat`` two figures: ``object_quat`` is the mean
  absolute error of the quaternion's components (unitless), ``orientation_rad`` the
  mean rotation angle between the predicted and the true orientation (radians). ``q``
  and ``-q`` are one rotation, so the true quaternion is first given the sign that
  puts it nearest the predicted one (for ``object_quat`` and the RMSE).
* ``open_loop[k]``: the same after ``k`` steps predicted from the model's own
  predictions with the recorded actions, from random start points of held-out
  episodes (windows that stay inside one episode).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ..contracts import DynamicsModel, OnDevice, StateLayout
from .reader import Split, TransitionDataset

#: Units of the state components in reports.
UNITS: dict[str, str] = {
    "joint_pos": "rad",
    "joint_vel": "rad/s",
    "object_pos": "m",
    "object_quat": "quaternion component",
    "orientation_rad": "rad (rotation angle)",
    "object_linvel": "m/s",
    "object_angvel": "rad/s",
}

#: Horizons of the open-loop errors (steps): 1, 2, 5 and 20.
OPEN_LOOP_STEPS = (1, 2, 5, 20)


def align_quat(ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``q`` or ``-q`` (rowwise), whichever is nearer ``ref`` (the same rotation)."""
    sign = np.where(np.sum(ref * q, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return q * sign


def rotation_angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between unit quaternions ``[..., 4]`` (either convention).

    Uses ``4 asin(|q1 - s q2| / 2)`` with ``s = sign(q1 . q2)``, accurate near zero.
    """
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    q2 = q2 / np.linalg.norm(q2, axis=-1, keepdims=True)
    sign = np.where(np.sum(q1 * q2, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    chord = np.linalg.norm(q1 - sign * q2, axis=-1)
    return 4.0 * np.arcsin(np.clip(chord / 2.0, 0.0, 1.0))


class ErrorSums:
    """Running sums of squared and absolute errors per component."""

    def __init__(self, layout: StateLayout) -> None:
        self.slices = {n: s for n, s in layout.slices().items() if n != "prev_action"}
        self.abs = {n: 0.0 for n in self.slices}
        self.values = {n: 0 for n in self.slices}
        self.sq = 0.0
        self.count = 0
        self.angle = 0.0
        self.rows = 0

    def add(self, pred: np.ndarray, true: np.ndarray) -> None:
        """Fold a batch of predicted and true states ``[B, S]``."""
        pred = pred.astype(np.float64)
        true = true.astype(np.float64)
        quat = self.slices.get("object_quat")
        if quat is not None and quat.stop - quat.start == 4:
            true = true.copy()
            true[:, quat] = align_quat(pred[:, quat], true[:, quat])
        for name, s in self.slices.items():
            err = pred[:, s] - true[:, s]
            self.abs[name] += float(np.abs(err).sum())
            self.values[name] += err.size
            self.sq += float(np.square(err).sum())
            self.count += err.size
        if "object_quat" in self.slices and self.slices["object_quat"].stop - \
                self.slices["object_quat"].start == 4:
            s = self.slices["object_quat"]
            self.angle += float(rotation_angle(pred[:, s], true[:, s]).sum())
        self.rows += len(pred)

    def result(self) -> dict[str, Any]:
        """``{"rmse", "mae": {component: value}, "transitions"}``."""
        mae = {n: self.abs[n] / max(self.values[n], 1) for n in self.slices}
        if "object_quat" in self.slices:
            mae["orientation_rad"] = self.angle / max(self.rows, 1)
        return {"rmse": float(np.sqrt(self.sq / max(self.count, 1))), "mae": mae,
                "transitions": self.rows}


class NoChange(DynamicsModel):
    """The baseline "nothing moves": ``next_state = state`` (``prev_action`` = the action).

    A model's errors mean something only beside this one's: the object moves little in
    one step, so small object errors can still be no better than predicting no motion.
    """

    def __init__(self, layout: StateLayout, action_size: int) -> None:
        self.layout, self.action_size = layout, action_size
        self.prev = layout.slices().get("prev_action")

    def predict(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        out = state.clone()
        if self.prev is not None:
            out[:, self.prev] = action.clamp(-1.0, 1.0)
        return out

    def save(self, directory: Any) -> None:  # pragma: no cover - nothing to save
        raise NotImplementedError("the no-change baseline has no weights")


def _predict(model: DynamicsModel, state: np.ndarray, action: np.ndarray,
             device: torch.device) -> np.ndarray:
    s = torch.from_numpy(np.ascontiguousarray(state, dtype=np.float32)).to(device)
    a = torch.from_numpy(np.ascontiguousarray(action, dtype=np.float32)).to(device)
    return model.predict(s, a).detach().float().cpu().numpy()


def _device(model: DynamicsModel) -> torch.device:
    return torch.device(model.device) if isinstance(model, OnDevice) else torch.device("cpu")


def one_step_errors(model: DynamicsModel, split: Split, batch_size: int = 16384,
                    max_transitions: int | None = None) -> dict[str, Any]:
    """One-step errors of ``model`` on ``split`` (see the module docstring)."""
    sums = ErrorSums(split.dataset.layout)
    device = _device(model)
    for batch in split.iter_batches(batch_size):
        pred = _predict(model, batch["state"], batch["action"], device)
        sums.add(pred, batch["next_state"])
        if max_transitions is not None and sums.rows >= max_transitions:
            break
    return sums.result()


def sample_episodes(split: Split, max_rows: int, seed: int) -> list[int]:
    """A seeded random subset of ``split``'s episodes holding about ``max_rows`` rows."""
    rng = np.random.default_rng(seed)
    chosen, rows = [], 0
    for e in rng.permutation(split.episodes):
        chosen.append(int(e))
        rows += int(split.dataset.lengths[e])
        if rows >= max_rows:
            break
    return sorted(chosen)


def open_loop_errors(model: DynamicsModel, split: Split,
                     horizons: tuple[int, ...] = OPEN_LOOP_STEPS, max_windows: int = 4096,
                     max_rows: int = 200_000, seed: int = 0) -> dict[str, Any]:
    """Errors after ``k`` open-loop steps for each ``k`` in ``horizons``.

    Returns:
        ``{str(k): {"rmse", "mae", "transitions"}}``; a horizon no episode is long enough
        for has ``"transitions": 0`` and no error values.
    """
    ds: TransitionDataset = split.dataset
    episodes = sample_episodes(split, max_rows, seed)
    data = ds.read_episodes(episodes, ("state", "action", "next_state"))
    lengths = ds.lengths[episodes]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    rng = np.random.default_rng(seed + 1)
    device = _device(model)
    out: dict[str, Any] = {}
    for k in horizons:
        valid = [np.arange(st, st + n - k + 1) for st, n in zip(starts, lengths) if n >= k]
        sums = ErrorSums(ds.layout)
        if valid:
            rows = np.concatenate(valid)
            if len(rows) > max_windows:
                rows = np.sort(rng.choice(rows, size=max_windows, replace=False))
            state = data["state"][rows]
            for h in range(k):
                state = _predict(model, state, data["action"][rows + h], device)
            sums.add(state, data["next_state"][rows + k - 1])
        result = sums.result()
        if result["transitions"] == 0:
            result = {"transitions": 0}
        out[str(k)] = result
    return out


def trajectory(model: DynamicsModel, dataset: TransitionDataset, episode: int,
               max_steps: int = 200, restart_every: int = 20) -> dict[str, np.ndarray]:
    """True, one-step and open-loop states along one episode (for the plot).

    Returns:
        ``true`` ``[T, S]`` (the next states), ``one_step`` ``[T, S]`` (predicted from
        the true state), ``open_loop`` ``[T, S]`` (rolled from the true state at every
        ``restart_every``-th step with the recorded actions).
    """
    data = dataset.episode(episode, ("state", "action", "next_state"))
    n = min(len(data["state"]), max_steps)
    state, action, true = data["state"][:n], data["action"][:n], data["next_state"][:n]
    device = _device(model)
    one_step = _predict(model, state, action, device)
    open_loop = np.empty_like(true)
    current = None
    for t in range(n):
        if t % restart_every == 0:
            current = state[t:t + 1]
        current = _predict(model, current, action[t:t + 1], device)
        open_loop[t] = current[0]
    q = dataset.layout.slices().get("object_quat")
    if q is not None and q.stop - q.start == 4:  # one sign along the episode, for plotting
        true = true.copy()
        for t in range(1, n):
            true[t, q] = align_quat(true[t - 1, q], true[t, q])
        one_step[:, q] = align_quat(true[:, q], one_step[:, q])
        open_loop[:, q] = align_quat(true[:, q], open_loop[:, q])
    return {"true": true, "one_step": one_step, "open_loop": open_loop}
