"""Merging dataset shards (from several workers, or partial shards after a crash)."""

from __future__ import annotations

import os
import secrets
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import UserError
from ..runs import sha256_of
from . import schema
from .h5out import H5Out, sync_dir
from .reader import TransitionDataset

#: Attributes that must agree between shards for a merge to make sense.
MUST_AGREE = ("simulator", "sim_options", "action_size", "goal_size")
#: Attributes recomputed for the merged file rather than copied from the first shard.
RECOMPUTED = ("num_transitions", "num_episodes", "complete", "created", "num_envs",
              schema.JSON_ATTRS_KEY)


def merge_datasets(inputs: Sequence[Path], out: Path, overwrite: bool = False,
                   attrs: dict[str, Any] | None = None, block_rows: int = 65536) -> Path:
    """Merge transition datasets into one file, episode by episode.

    The shards must share their state layout, action and goal sizes, simulator and
    simulator options. The merged file takes the first shard's attributes, plus
    ``merged_from`` (file name, sha256, transitions, episodes, seed, complete of each
    shard) and ``seeds``; ``/episodes/shard`` says which shard each episode came from.
    The output is written under a temporary name and renamed into place.

    Args:
        inputs: the shard files (complete or partial).
        out: the merged file.
        overwrite: replace an existing ``out``.
        attrs: extra attributes for the merged file (override the first shard's).
        block_rows: transitions copied per write.

    Returns:
        ``out``.

    Raises:
        UserError: no inputs, an unreadable shard, shards that disagree, or an existing
            ``out`` without ``overwrite``.
    """
    inputs = [Path(p) for p in inputs]
    out = Path(out)
    if not inputs:
        raise UserError("merge: no input datasets given")
    if out.exists() and not overwrite:
        raise UserError(f"{out} exists; pass --force to overwrite it")
    if any(p.resolve() == out.resolve() for p in inputs if p.exists()):
        raise UserError(f"merge: the output {out} is also an input")
    shards = [TransitionDataset(p) for p in inputs]
    try:
        first = shards[0]
        for ds in shards[1:]:
            schema.check_layout(first.layout, ds.layout, f"dataset {first.path}",
                                f"dataset {ds.path}")
            for key in MUST_AGREE:
                if first.attrs.get(key) != ds.attrs.get(key):
                    raise UserError(f"merge: {ds.path} and {first.path} differ in {key}: "
                                    + differences(ds.attrs.get(key), first.attrs.get(key),
                                                  key))
        merged_attrs = {k: v for k, v in first.attrs.items() if k not in RECOMPUTED}
        merged_attrs["merged_from"] = [
            {"file": ds.path.name, "sha256": sha256_of(ds.path),
             "num_transitions": ds.num_transitions, "num_episodes": ds.num_episodes,
             "seed": ds.attrs.get("seed"), "complete": ds.complete}
            for ds in shards
        ]
        merged_attrs["seeds"] = [ds.attrs.get("seed") for ds in shards]
        merged_attrs["num_envs"] = sum(int(ds.attrs.get("num_envs", 0)) for ds in shards)
        merged_attrs["partial_inputs"] = sum(not ds.complete for ds in shards)
        merged_attrs.update(attrs or {})
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.merging-{os.getpid()}-{secrets.token_hex(3)}")
        writer = H5Out(tmp, first.layout, first.action_size, first.goal_size)
        try:
            for k, ds in enumerate(shards):
                _copy_shard(ds, k, writer, block_rows)
            merged_attrs.update(complete=True, num_transitions=writer.rows,
                                num_episodes=writer.episodes)
            writer.finish(merged_attrs)
        except BaseException:
            writer.discard()
            raise
        os.replace(tmp, out)
        sync_dir(out.parent)
    finally:
        for ds in shards:
            ds.close()
    return out


def differences(a: Any, b: Any, name: str, most: int = 4) -> str:
    """``a`` against ``b`` in a few words: for nested dicts only the dotted keys whose
    values differ (at most ``most`` of them), e.g. ``task.goal_mode 'any' vs
    'vertical'``."""
    found: list[str] = []

    def walk(x: Any, y: Any, path: str) -> None:
        if isinstance(x, dict) and isinstance(y, dict):
            for k in sorted(set(x) | set(y), key=str):
                walk(x.get(k), y.get(k), f"{path}.{k}" if path else str(k))
        elif x != y:
            found.append(f"{path or name} {x!r} vs {y!r}")

    walk(a, b, "")
    more = f" (and {len(found) - most} more)" if len(found) > most else ""
    return "; ".join(found[:most]) + more


def _copy_shard(ds: TransitionDataset, shard: int, writer: H5Out, block_rows: int) -> None:
    fields = [f for f in schema.TRANSITION_FIELDS if f != "goal" or ds.goal_size > 0]
    batch: list[int] = []
    rows = 0
    for e in range(ds.num_episodes):
        batch.append(e)
        rows += int(ds.lengths[e])
        if rows >= block_rows or e == ds.num_episodes - 1:
            data = ds.read_episodes(batch, fields)
            episodes = []
            offset = 0
            for i in batch:
                n = int(ds.lengths[i])
                episode: dict[str, Any] = {f: data[f][offset:offset + n] for f in fields}
                episode.update(env=int(ds.envs[i]), end=int(ds.ends[i]), shard=shard)
                episodes.append(episode)
                offset += n
            writer.append(episodes)
            batch, rows = [], 0
