"""Low-level appending to a transition-dataset file (used by the writer and by merge)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..contracts import StateLayout
from . import schema


class H5Out:
    """An open, growing dataset file: creates the datasets and appends whole episodes.

    Args:
        path: the file to create (truncated if it exists; callers pass a temporary name).
        layout: the state layout.
        action_size: length of an action.
        goal_size: length of a goal (0: no ``goal`` dataset is written).
    """

    def __init__(self, path: Path, layout: StateLayout, action_size: int,
                 goal_size: int) -> None:
        self.path = Path(path)
        self.layout = layout
        self.widths = {
            "state": layout.size,
            "action": int(action_size),
            "next_state": layout.size,
            "goal": int(goal_size),
        }
        self.file = h5py.File(self.path, "w")
        self.rows = 0
        self.episodes = 0
        for name, (dtype, two_d) in schema.TRANSITION_FIELDS.items():
            if two_d and self.widths[name] == 0:
                continue
            shape = (0, self.widths[name]) if two_d else (0,)
            chunks = (schema.CHUNK_ROWS, self.widths[name]) if two_d else (schema.CHUNK_ROWS,)
            self.file.create_dataset(
                name, shape=shape, maxshape=(None, *shape[1:]), dtype=dtype, chunks=chunks,
                compression="gzip", compression_opts=schema.GZIP_LEVEL, shuffle=True,
            )
        group = self.file.create_group("episodes")
        for name, dtype in schema.EPISODE_FIELDS.items():
            group.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype,
                                 chunks=(1024,), compression="gzip",
                                 compression_opts=schema.GZIP_LEVEL)

    def append(self, episodes: list[dict[str, Any]]) -> None:
        """Append episodes; each has every transition field plus ``env``, ``end``, ``shard``.

        The episodes' rows are written contiguously, in the order given.
        """
        if not episodes:
            return
        lengths = np.array([len(ep["reward"]) for ep in episodes], dtype=np.int64)
        n = int(lengths.sum())
        for name in schema.TRANSITION_FIELDS:
            if name not in self.file:
                continue
            ds = self.file[name]
            block = np.concatenate([np.asarray(ep[name]) for ep in episodes], axis=0)
            ds.resize(self.rows + n, axis=0)
            ds[self.rows:self.rows + n] = block
        starts = self.rows + np.concatenate([[0], np.cumsum(lengths)[:-1]])
        meta = {
            "start": starts,
            "length": lengths,
            "env": np.array([ep["env"] for ep in episodes]),
            "end": np.array([ep["end"] for ep in episodes]),
            "shard": np.array([ep.get("shard", 0) for ep in episodes]),
        }
        group = self.file["episodes"]
        e = len(episodes)
        for name, values in meta.items():
            ds = group[name]
            ds.resize(self.episodes + e, axis=0)
            ds[self.episodes:self.episodes + e] = values
        self.rows += n
        self.episodes += e
        self.file.flush()

    def finish(self, attrs: dict[str, Any]) -> None:
        """Write the attributes, close the file and sync it to disk."""
        for key, value in schema.encode_attrs(attrs).items():
            self.file.attrs[key] = value
        self.file.close()
        with open(self.path, "rb") as fh:
            os.fsync(fh.fileno())

    def discard(self) -> None:
        """Close without finishing and remove the file."""
        try:
            self.file.close()
        finally:
            self.path.unlink(missing_ok=True)


def free_partial_name(final: Path) -> Path:
    """``<stem>.partial-<k>.h5`` beside ``final``, with the first ``k`` not taken."""
    final = Path(final)
    stem = final.name[: -len(final.suffix)] if final.suffix else final.name
    k = 1
    while True:
        candidate = final.with_name(f"{stem}.partial-{k}.h5")
        if not candidate.exists():
            return candidate
        k += 1


def sync_dir(path: Path) -> None:
    """fsync a directory so that a rename in it is durable (best effort)."""
    try:
        fd = os.open(str(path), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
