"""Reading transition datasets: validation, episode-wise splits and streamed batches.

Usage::

    ds = TransitionDataset("cube.h5")
    splits = ds.split(val=0.1, test=0.1, seed=0)      # by episode, never by transition
    for batch in splits.train.iter_batches(512, shuffle=True, seed=1):
        batch["state"], batch["action"], batch["next_state"]   # numpy float32

A split whose fields fit in ``max_memory_bytes`` is read once and kept in memory;
a larger one is streamed from disk in shuffled blocks of whole episodes.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..contracts import StateLayout
from ..errors import UserError
from . import schema

#: Fields a dynamics model trains on.
MODEL_FIELDS = ("state", "action", "next_state")


class TransitionDataset:
    """An open transition dataset (read only).

    Args:
        path: the HDF5 file.
        max_memory_bytes: splits up to this size are cached in memory when iterated.

    Raises:
        UserError: missing file, or a file that is truncated, corrupt or not a
            transition dataset (one line naming the file).
    """

    def __init__(self, path: Path, max_memory_bytes: int = 2 << 30) -> None:
        self.path = Path(path)
        self.max_memory_bytes = int(max_memory_bytes)
        if not self.path.is_file():
            raise UserError(f"dataset not found: {self.path}")
        try:
            self.file = h5py.File(self.path, "r")
        except OSError as exc:
            raise UserError(f"{self.path}: not a readable HDF5 file (truncated or corrupt?): "
                            f"{_first_line(exc)}") from exc
        try:
            self._validate()
        except UserError:
            self.file.close()
            raise
        except (OSError, KeyError, ValueError, TypeError) as exc:
            self.file.close()
            raise UserError(f"{self.path}: corrupt transition dataset: {_first_line(exc)}") \
                from exc

    def _validate(self) -> None:
        attrs = schema.decode_attrs(self.file.attrs)
        if attrs.get("schema") != schema.SCHEMA_NAME:
            raise UserError(f"{self.path}: not a lookahead transition dataset "
                            f"(schema attribute {attrs.get('schema')!r})")
        if int(attrs.get("schema_version", -1)) != schema.SCHEMA_VERSION:
            raise UserError(f"{self.path}: dataset schema version {attrs.get('schema_version')}"
                            f" is not the supported version {schema.SCHEMA_VERSION}")
        missing = [k for k in schema.REQUIRED_ATTRS if k not in attrs]
        if missing:
            raise UserError(f"{self.path}: dataset lacks attributes {', '.join(missing)}")
        self.attrs = attrs
        self.layout: StateLayout = schema.layout_of(attrs)
        self.action_size = int(attrs["action_size"])
        self.goal_size = int(attrs["goal_size"])
        group = self.file["episodes"]
        self.starts = group["start"][:].astype(np.int64)
        self.lengths = group["length"][:].astype(np.int64)
        self.ends = group["end"][:].astype(np.int8)
        self.envs = group["env"][:].astype(np.int32)
        n = int(self.file["reward"].shape[0])
        widths = {"state": self.layout.size, "next_state": self.layout.size,
                  "action": self.action_size}
        for name, width in widths.items():
            shape = self.file[name].shape
            if shape != (n, width):
                raise UserError(f"{self.path}: dataset '{name}' has shape {shape}, expected "
                                f"({n}, {width})")
        expected_starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)
        if (len(self.starts) != len(self.lengths) or int(self.lengths.sum()) != n
                or not np.array_equal(self.starts, expected_starts[: len(self.starts)])):
            raise UserError(f"{self.path}: episode index does not match the {n} transitions")
        if n != int(attrs["num_transitions"]):
            raise UserError(f"{self.path}: holds {n} transitions but its attributes say "
                            f"{attrs['num_transitions']}")
        self.num_transitions = n
        self.num_episodes = len(self.lengths)

    # -- basic access ------------------------------------------------------------------

    def close(self) -> None:
        self.file.close()

    def __enter__(self) -> TransitionDataset:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def complete(self) -> bool:
        """False for a partial shard kept after a crash or Ctrl-C."""
        return bool(self.attrs.get("complete", False))

    def row_bytes(self, fields: Sequence[str] = MODEL_FIELDS) -> int:
        """Bytes one transition takes in memory for ``fields``."""
        widths = {"state": self.layout.size, "next_state": self.layout.size,
                  "action": self.action_size, "goal": self.goal_size,
                  "reward": 1, "terminated": 0.25, "truncated": 0.25}
        return int(sum(4 * widths[f] for f in fields))

    def read(self, start: int, stop: int, fields: Sequence[str] = MODEL_FIELDS
             ) -> dict[str, np.ndarray]:
        """Rows ``[start, stop)`` of ``fields`` as numpy arrays.

        Raises:
            UserError: if the file cannot be read there (truncated or corrupt).
        """
        out: dict[str, np.ndarray] = {}
        try:
            for name in fields:
                if name == "goal" and "goal" not in self.file:
                    out[name] = np.zeros((stop - start, 0), dtype=np.float32)
                else:
                    out[name] = self.file[name][start:stop]
        except (OSError, ValueError) as exc:
            raise UserError(f"{self.path}: cannot read rows {start}..{stop} (truncated or "
                            f"corrupt?): {_first_line(exc)}") from exc
        return out

    def read_episodes(self, episodes: Sequence[int], fields: Sequence[str] = MODEL_FIELDS
                      ) -> dict[str, np.ndarray]:
        """The rows of ``episodes`` (in the given order), concatenated."""
        parts: list[dict[str, np.ndarray]] = []
        for a, b in _ranges(self.starts, self.lengths, episodes):
            parts.append(self.read(a, b, fields))
        if not parts:
            return {f: self.read(0, 0, [f])[f] for f in fields}
        return {f: np.concatenate([p[f] for p in parts], axis=0) for f in fields}

    def episode(self, index: int, fields: Sequence[str] = schema.TRANSITION_FIELDS
                ) -> dict[str, np.ndarray]:
        """All fields of one episode, in time order."""
        start = int(self.starts[index])
        return self.read(start, start + int(self.lengths[index]), fields)

    # -- splits ------------------------------------------------------------------------

    def split(self, val: float = 0.1, test: float = 0.1, seed: int = 0) -> DatasetSplits:
        """Split into train, validation and test sets by episode (seeded).

        Episodes are shuffled with ``seed``; the test set takes whole episodes until it
        holds ``test`` of the transitions, then the validation set, and the rest is the
        training set. No episode is in two sets.

        Raises:
            UserError: bad fractions, or too few episodes for a non-empty set each.
        """
        if val < 0 or test < 0 or val + test >= 1:
            raise UserError(f"split fractions val={val}, test={test}: need val, test >= 0 "
                            "and val + test < 1")
        needed = 1 + (val > 0) + (test > 0)
        if self.num_episodes < needed:
            raise UserError(f"{self.path}: holds {self.num_episodes} episode(s); a split into "
                            f"train/val/test needs at least {needed}; collect more data")
        order = np.random.default_rng(seed).permutation(self.num_episodes)
        total = self.num_transitions
        sets: dict[str, list[int]] = {"test": [], "val": [], "train": []}
        position = 0
        for name, fraction in (("test", test), ("val", val)):
            if fraction <= 0:
                continue
            # Leave at least one episode for each set still to fill (val, then train).
            later = 1 + (name == "test" and val > 0)
            taken = 0
            while position < len(order) - later and (not sets[name]
                                                     or taken < fraction * total):
                index = int(order[position])
                sets[name].append(index)
                taken += int(self.lengths[index])
                position += 1
        sets["train"] = [int(i) for i in order[position:]]
        return DatasetSplits(
            self,
            train=Split(self, "train", sets["train"]),
            val=Split(self, "val", sets["val"]),
            test=Split(self, "test", sets["test"]),
        )


@dataclass
class DatasetSplits:
    """Train, validation and test splits of one dataset (what dynamics plugins fit on).

    Attributes:
        dataset: the dataset.
        train: the training split.
        val: the validation split (early stopping).
        test: the held-out split (reports).
    """

    dataset: TransitionDataset
    train: Split
    val: Split
    test: Split

    @property
    def layout(self) -> StateLayout:
        return self.dataset.layout

    @property
    def action_size(self) -> int:
        return self.dataset.action_size

    def describe(self) -> dict[str, int]:
        """Episodes and transitions of each split."""
        out: dict[str, int] = {}
        for split in (self.train, self.val, self.test):
            out[f"{split.name}_episodes"] = len(split.episodes)
            out[f"{split.name}_transitions"] = split.num_transitions
        return out


class Split:
    """A set of whole episodes of a dataset.

    Args:
        dataset: the dataset.
        name: ``train``, ``val`` or ``test``.
        episodes: episode indices (stored sorted, so reads go forward through the file).
    """

    def __init__(self, dataset: TransitionDataset, name: str, episodes: Sequence[int]) -> None:
        self.dataset = dataset
        self.name = name
        self.episodes = np.array(sorted(int(e) for e in episodes), dtype=np.int64)
        self.num_transitions = int(dataset.lengths[self.episodes].sum()) if len(
            self.episodes) else 0
        self._cache: dict[str, np.ndarray] | None = None
        self._cache_fields: tuple[str, ...] = ()

    def __len__(self) -> int:
        return self.num_transitions

    def nbytes(self, fields: Sequence[str] = MODEL_FIELDS) -> int:
        return self.num_transitions * self.dataset.row_bytes(fields)

    def fits_in_memory(self, fields: Sequence[str] = MODEL_FIELDS) -> bool:
        return self.nbytes(fields) <= self.dataset.max_memory_bytes

    def arrays(self, fields: Sequence[str] = MODEL_FIELDS) -> dict[str, np.ndarray]:
        """The whole split in memory (cached).

        Raises:
            UserError: if it is larger than the dataset's ``max_memory_bytes``.
        """
        fields = tuple(fields)
        if self._cache is not None and set(fields) <= set(self._cache_fields):
            return {f: self._cache[f] for f in fields}
        if not self.fits_in_memory(fields):
            raise UserError(f"{self.dataset.path}: the {self.name} split needs "
                            f"{self.nbytes(fields) / 2**30:.1f} GiB, over the memory limit of "
                            f"{self.dataset.max_memory_bytes / 2**30:.1f} GiB; stream it")
        self._cache = self.dataset.read_episodes(self.episodes, fields)
        self._cache_fields = fields
        return dict(self._cache)

    def iter_batches(self, batch_size: int, fields: Sequence[str] = MODEL_FIELDS,
                     shuffle: bool = False, seed: int = 0, drop_last: bool = False,
                     block_rows: int | None = None) -> Iterator[dict[str, np.ndarray]]:
        """Batches of transitions; in memory when the split fits, else streamed.

        Args:
            batch_size: rows per batch.
            fields: which fields each batch holds.
            shuffle: shuffle rows (streamed: episodes are shuffled, then rows within
                blocks of about ``block_rows`` transitions).
            seed: seed of the shuffle.
            drop_last: skip a last batch smaller than ``batch_size``.
            block_rows: rows per streamed block (default: a quarter of the memory limit).
        """
        rng = np.random.default_rng(seed)
        if self.fits_in_memory(fields) and block_rows is None:
            data = self.arrays(fields)
            order = rng.permutation(self.num_transitions) if shuffle else None
            yield from _batches(data, order, batch_size, drop_last)
            return
        rows = block_rows or max(batch_size, self.dataset.max_memory_bytes // 4
                                 // max(1, self.dataset.row_bytes(fields)))
        episodes = rng.permutation(self.episodes) if shuffle else self.episodes
        carry: dict[str, np.ndarray] | None = None
        block: list[int] = []
        block_len = 0
        for i, episode in enumerate(episodes):
            block.append(int(episode))
            block_len += int(self.dataset.lengths[episode])
            if block_len < rows and i < len(episodes) - 1:
                continue
            data = self.dataset.read_episodes(sorted(block) if shuffle else block, fields)
            block, block_len = [], 0
            if carry is not None:
                data = {f: np.concatenate([carry[f], data[f]]) for f in fields}
            n = len(data[fields[0]])
            order = rng.permutation(n) if shuffle else np.arange(n)
            full = (n // batch_size) * batch_size
            yield from _batches(data, order[:full], batch_size, drop_last=True)
            carry = {f: data[f][order[full:]] for f in fields}
        if carry is not None and len(carry[fields[0]]) and not drop_last:
            yield carry


def _batches(data: dict[str, np.ndarray], order: np.ndarray | None, batch_size: int,
             drop_last: bool) -> Iterator[dict[str, np.ndarray]]:
    n = len(next(iter(data.values())))
    stop = (n // batch_size) * batch_size if drop_last else n
    for a in range(0, stop, batch_size):
        b = min(a + batch_size, n)
        if order is None:
            yield {f: v[a:b] for f, v in data.items()}
        else:
            idx = order[a:b]
            yield {f: v[idx] for f, v in data.items()}


def _ranges(starts: np.ndarray, lengths: np.ndarray, episodes: Sequence[int]
            ) -> list[tuple[int, int]]:
    """Row ranges of ``episodes``, adjacent ones merged (order kept)."""
    out: list[tuple[int, int]] = []
    for e in episodes:
        a, b = int(starts[e]), int(starts[e] + lengths[e])
        if out and out[-1][1] == a:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def open_dataset(path: Path | None, role: str = "--dataset", **kw: Any) -> TransitionDataset:
    """Open a dataset given on the command line.

    Raises:
        UserError: missing flag or any problem :class:`TransitionDataset` reports.
    """
    if path is None:
        raise UserError(f"{role} is required")
    return TransitionDataset(path, **kw)
