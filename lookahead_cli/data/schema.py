"""The HDF5 transition-dataset schema: names, attributes, and their encoding.

A dataset file holds one flat, episode-contiguous table of transitions
``(state, action, next_state, goal, reward, terminated, truncated)`` and an episode
index (``/episodes/*``) that says where each episode starts and how it ended. Every
episode's transitions are stored contiguously, in time order. See ``docs/datasets.md``.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from ..contracts import StateLayout
from ..layouts import FullLayout, require_match

#: The ``schema`` attribute every dataset file carries.
SCHEMA_NAME = "lookahead.transitions"
#: Bumped on an incompatible change of the layout below.
SCHEMA_VERSION = 1

#: Per-transition datasets, their dtype and whether they have a second dimension.
TRANSITION_FIELDS: dict[str, tuple[str, bool]] = {
    "state": ("float32", True),
    "action": ("float32", True),
    "next_state": ("float32", True),
    "goal": ("float32", True),
    "reward": ("float32", False),
    "terminated": ("bool", False),
    "truncated": ("bool", False),
}

#: Per-episode datasets under ``/episodes``.
EPISODE_FIELDS: dict[str, str] = {
    "start": "int64",
    "length": "int64",
    "env": "int32",
    "end": "int8",
    "shard": "int32",
}

#: Values of ``/episodes/end``.
END_OPEN, END_TERMINATED, END_TRUNCATED = 0, 1, 2
END_NAMES = {END_OPEN: "open", END_TERMINATED: "terminated", END_TRUNCATED: "truncated"}

#: Rows per HDF5 chunk of the transition datasets.
CHUNK_ROWS = 1024
#: gzip level of every dataset (with the byte-shuffle filter).
GZIP_LEVEL = 4

#: Attribute listing which other attributes hold JSON text (dicts, lists, ``None``).
JSON_ATTRS_KEY = "json_attrs"

#: Attributes every file has; the writer fills them.
REQUIRED_ATTRS = (
    "schema",
    "schema_version",
    "layout",
    "action_size",
    "goal_size",
    "num_transitions",
    "num_episodes",
    "complete",
)

#: Simulator options copied to top-level attributes for quick reading (when present).
SIM_OPTION_ATTRS = ("object", "actuation", "density", "size")


def sim_summary(simulator: Any, options: dict[str, Any]) -> str:
    """``pybullet (object cube, actuation full, density 1, size 1)``: the simulator and
    those of :data:`SIM_OPTION_ATTRS` it has (a simulator without them: its name only),
    for reports."""
    known = [f"{k} {options[k]}" for k in SIM_OPTION_ATTRS if options.get(k) is not None]
    return f"{simulator} ({', '.join(known)})" if known else str(simulator)


def encode_attrs(attrs: dict[str, Any]) -> dict[str, Any]:
    """Attributes as HDF5 can store them: scalars stay, the rest becomes JSON text.

    The names of JSON-encoded attributes are listed under :data:`JSON_ATTRS_KEY`.
    """
    out: dict[str, Any] = {}
    json_keys: list[str] = []
    for key, value in attrs.items():
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, (str, bool, int, float)):
            out[key] = value
        else:
            out[key] = json.dumps(value, default=str)
            json_keys.append(key)
    out[JSON_ATTRS_KEY] = json.dumps(sorted(json_keys))
    return out


def decode_attrs(raw: Any) -> dict[str, Any]:
    """The inverse of :func:`encode_attrs` on an ``h5py`` attribute manager."""
    json_keys = set(json.loads(_py(raw.get(JSON_ATTRS_KEY, "[]"))))
    out: dict[str, Any] = {}
    for key in raw.keys():
        if key == JSON_ATTRS_KEY:
            continue
        value = _py(raw[key])
        out[key] = json.loads(value) if key in json_keys else value
    return out


def _py(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def layout_of(attrs: dict[str, Any]) -> StateLayout:
    """The state layout recorded in a dataset's attributes."""
    return StateLayout.from_dict(attrs["layout"])


def check_layout(expected: StateLayout, got: StateLayout, expected_what: str,
                 got_what: str) -> None:
    """Refuse two different state layouts, naming both in one line (the state part of
    :func:`lookahead_cli.layouts.require_match`).

    Args:
        expected: the layout a model or simulator was built for.
        got: the layout of the data offered to it.
        expected_what: what ``expected`` belongs to, e.g. ``"the model"``.
        got_what: what ``got`` belongs to, e.g. ``"dataset cube.h5"``.

    Raises:
        UserError: if the layouts differ.
    """
    require_match(FullLayout(expected), FullLayout(got), expected_what, got_what)
