"""Streaming writer of transition datasets.

Usage::

    with TransitionWriter(path, layout=layout, action_size=A, goal_size=G,
                          num_envs=n, attrs={"simulator": "pybullet", ...}) as w:
        for each env step:
            w.add(state, action, next_state, goal, reward, terminated, truncated)

The file is written under a hidden temporary name and renamed onto ``path`` only when
it is complete (:meth:`TransitionWriter.close`, or leaving the ``with`` block normally).
If the block raises (Ctrl-C included), or :meth:`TransitionWriter.abort` is called, what
was collected is kept as ``<stem>.partial-<k>.h5`` beside ``path`` (its ``complete``
attribute is false) and ``path`` itself is never created. After a hard kill only the
hidden temporary file (``.<name>.writing-<pid>``) is left.
"""

from __future__ import annotations

import datetime as _dt
import os
import secrets
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..contracts import StateLayout
from ..errors import UserError
from . import schema
from .h5out import H5Out, free_partial_name, sync_dir

_FIELDS = tuple(schema.TRANSITION_FIELDS)


class TransitionWriter:
    """Writes the transitions of ``num_envs`` parallel environments, split into episodes.

    Each call to :meth:`add` is one environment step of every copy. A copy's episode
    ends where ``terminated | truncated``; its transitions are then written
    contiguously. Episodes still open when the writer closes are written too, with
    ``end = open`` in the episode index.

    Args:
        path: the final file name (``.h5``).
        layout: the state layout of ``state`` and ``next_state``.
        action_size: length of an action.
        goal_size: length of a goal (0 for a task without goals).
        num_envs: number of copies stepped together.
        attrs: extra self-describing attributes (simulator name and options, policy
            sha256, seed, ...); scalars are stored as is, the rest as JSON.
        overwrite: replace an existing ``path`` (otherwise that is an error).
        flush_rows: write buffered episodes to disk once they hold this many rows.
        max_episode_rows: cut an episode that grows past this many steps into open
            segments, so memory stays bounded.

    Raises:
        UserError: if ``path`` exists and ``overwrite`` is false.
    """

    def __init__(self, path: Path, layout: StateLayout, action_size: int, goal_size: int,
                 num_envs: int, attrs: dict[str, Any] | None = None, overwrite: bool = False,
                 flush_rows: int = 16384, max_episode_rows: int = 100_000) -> None:
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise UserError(f"{self.path} exists; pass --force to overwrite it")
        if num_envs <= 0:
            raise ValueError("num_envs must be positive")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.layout = layout
        self.action_size = int(action_size)
        self.goal_size = int(goal_size)
        self.num_envs = int(num_envs)
        self.attrs = dict(attrs or {})
        self.flush_rows = int(flush_rows)
        self.max_episode_rows = int(max_episode_rows)
        self.final_path: Path | None = None
        self.partial_path: Path | None = None
        self.num_transitions = 0
        self.num_episodes = 0
        token = secrets.token_hex(3)
        self._tmp = self.path.with_name(f".{self.path.name}.writing-{os.getpid()}-{token}")
        self._out: H5Out | None = H5Out(self._tmp, layout, action_size, goal_size)
        self._steps: list[tuple[np.ndarray, ...]] = []  # one tuple of arrays per step
        self._base = 0  # global step index of self._steps[0]
        self._t = 0  # global step index of the next add()
        self._open_start = np.zeros(self.num_envs, dtype=np.int64)
        self._pending: list[dict[str, Any]] = []
        self._pending_rows = 0
        self._widths = {"state": layout.size, "action": self.action_size,
                        "next_state": layout.size, "goal": self.goal_size}

    # -- writing ---------------------------------------------------------------------

    def add(self, state: Any, action: Any, next_state: Any, goal: Any, reward: Any,
            terminated: Any, truncated: Any) -> None:
        """Record one step of every copy (arrays ``[num_envs, ...]``).

        Args:
            state: states before the step ``[n, S]``.
            action: the actions applied ``[n, A]``.
            next_state: states after the step ``[n, S]``; where an episode ended, the
                final state of that episode (before the reset).
            goal: goals in force during the step ``[n, G]`` (ignored when ``G == 0``).
            reward: rewards ``[n]``.
            terminated: episode ended by the task ``[n]``.
            truncated: episode ended by the time limit ``[n]``.
        """
        if self._out is None:
            raise RuntimeError("TransitionWriter is closed")
        n = self.num_envs
        arrays = []
        for name, value in zip(_FIELDS, (state, action, next_state, goal, reward, terminated,
                                         truncated)):
            dtype, two_d = schema.TRANSITION_FIELDS[name]
            if two_d:
                width = self._widths[name]
                if width == 0:
                    arrays.append(np.zeros((n, 0), dtype=np.float32))
                    continue
                arr = _to_numpy(value).astype(dtype, copy=True).reshape(n, width)
            else:
                arr = _to_numpy(value).astype(dtype, copy=True).reshape(n)
            arrays.append(arr)
        self._steps.append(tuple(arrays))
        done = arrays[5] | arrays[6]
        self._t += 1
        length = self._t - self._open_start
        for i in np.flatnonzero(done | (length >= self.max_episode_rows)):
            if done[i]:
                end = schema.END_TERMINATED if arrays[5][i] else schema.END_TRUNCATED
            else:
                end = schema.END_OPEN
            self._cut(int(i), end)
        self._prune()
        if self._pending_rows >= self.flush_rows:
            self._flush()

    def _cut(self, env: int, end: int) -> None:
        """Move env ``env``'s open episode (up to the current step) to the write buffer."""
        start = int(self._open_start[env])
        rows = range(start - self._base, self._t - self._base)
        if len(rows) > 0:
            episode: dict[str, Any] = {"env": env, "end": end, "shard": 0}
            for k, name in enumerate(_FIELDS):
                episode[name] = np.stack([self._steps[r][k][env] for r in rows])
            self._pending.append(episode)
            self._pending_rows += len(rows)
        self._open_start[env] = self._t

    def _prune(self) -> None:
        oldest = int(self._open_start.min())
        drop = oldest - self._base
        if drop > 0:
            del self._steps[:drop]
            self._base = oldest

    def _flush(self) -> None:
        if self._out is not None and self._pending:
            self._out.append(self._pending)
            self.num_transitions = self._out.rows
            self.num_episodes = self._out.episodes
        self._pending = []
        self._pending_rows = 0

    # -- finishing -------------------------------------------------------------------

    def _final_attrs(self, complete: bool) -> dict[str, Any]:
        attrs: dict[str, Any] = {
            "schema": schema.SCHEMA_NAME,
            "schema_version": schema.SCHEMA_VERSION,
            "tool_version": __version__,
            "created": _dt.datetime.now(_dt.UTC).isoformat(),
            "layout": self.layout.to_dict(),
            "action_size": self.action_size,
            "goal_size": self.goal_size,
            "num_envs": self.num_envs,
        }
        sim_options = self.attrs.get("sim_options")
        if isinstance(sim_options, dict):
            for key in schema.SIM_OPTION_ATTRS:
                if key in sim_options and key not in self.attrs:
                    attrs[key] = sim_options[key]
        attrs.update(self.attrs)
        attrs.update(complete=complete, num_transitions=self.num_transitions,
                     num_episodes=self.num_episodes)
        return attrs

    def _finish(self, complete: bool) -> Path | None:
        out, self._out = self._out, None
        if out is None:
            return self.final_path or self.partial_path
        for env in range(self.num_envs):
            self._cut(env, schema.END_OPEN)
        self._steps = []
        self._out = out
        self._flush()
        self._out = None
        if not complete and out.rows == 0:
            out.discard()
            return None
        out.finish(self._final_attrs(complete))
        target = self.path if complete else free_partial_name(self.path)
        os.replace(self._tmp, target)
        sync_dir(target.parent)
        if complete:
            self.final_path = target
        else:
            self.partial_path = target
        return target

    def close(self) -> Path:
        """Write what is buffered and rename the file onto its final name.

        Returns:
            the final path.
        """
        path = self._finish(complete=True)
        if path is None:  # pragma: no cover - only after abort()
            raise RuntimeError("TransitionWriter was aborted")
        return path

    def abort(self) -> Path | None:
        """Keep what was collected as ``<stem>.partial-<k>.h5``; never touch ``path``.

        Returns:
            the partial file, or ``None`` when nothing was collected (no file is kept).
        """
        return self._finish(complete=False)

    def __enter__(self) -> TransitionWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _to_numpy(value: Any) -> np.ndarray:
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    return np.asarray(value)
