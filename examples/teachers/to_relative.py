"""Rewrite a teacher's transition file (absolute actions) for a student whose task moves
its targets by relative steps (``sim.options.task.action_mode: relative``).

Under relative actions the in-hand state holds one more component, ``command`` (the
targets the hand follows, in the actions' [-1, 1] units), after ``prev_action``; and an
action is a step, ``command' = clip(command + relative_step * action)``. This script
copies the file and, row by row:

- ``command`` := the teacher's previous absolute action (the targets it had set);
- ``action`` := ``clip((a - command) / relative_step, -1, 1)``, the step toward the
  teacher's new target (clipped where the teacher jumped farther than one step);
- ``prev_action`` := the previous row's new action (0 at an episode's first row), in
  ``state`` and ``next_state`` alike;
- the ``layout`` and ``sim_options`` attributes say so (``action_mode: relative``).

States are otherwise unchanged, so ``train-policy --demos OUT --set
demo_starts.share=...`` starts a relative-action student where the teacher stood.

    python examples/teachers/to_relative.py examples/teachers/cube-cem-mujoco/transitions.h5 \\
        runs/teacher-relative.h5 [--step 0.05]
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import h5py
import numpy as np


def _layout_with_command(layout: dict) -> tuple[dict, slice]:
    """The layout with ``command`` after ``prev_action``, and ``prev_action``'s slice."""
    comps, out, pos, prev = layout["components"], [], 0, None
    for c in comps:
        out.append({"name": c["name"], "size": c["size"], "start": pos,
                    "stop": pos + c["size"]})
        pos += c["size"]
        if c["name"] == "prev_action":
            prev = slice(c["start"], c["stop"])
            out.append({"name": "command", "size": c["size"], "start": pos,
                        "stop": pos + c["size"]})
            pos += c["size"]
    if prev is None or any(c["name"] == "command" for c in comps):
        raise SystemExit("the file's states have no prev_action, or already a command")
    return {"size": pos, "components": out}, prev


def to_relative(src: Path, dst: Path, step: float) -> dict:
    """Write ``dst`` from ``src`` (see the module); returns a short summary."""
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        layout, prev = _layout_with_command(json.loads(f.attrs["layout"]))
        state, next_state = f["state"][:], f["next_state"][:]
        absolute = np.clip(f["action"][:], -1.0, 1.0)
        command = state[:, prev]
        wanted = (absolute - command) / step
        relative = np.clip(wanted, -1.0, 1.0).astype(np.float32)
        before = np.zeros_like(relative)
        before[1:] = relative[:-1]
        before[f["episodes/start"][:]] = 0.0

        def widen(rows: np.ndarray, prev_action: np.ndarray) -> np.ndarray:
            # prev_action := relative actions; command := the targets in force
            return np.concatenate([rows[:, :prev.start], prev_action, rows[:, prev],
                                   rows[:, prev.stop:]], axis=1)

        for name, data in (("state", widen(state, before)),
                           ("next_state", widen(next_state, relative)),
                           ("action", relative)):
            old = f[name]
            chunks, compression, level = old.chunks, old.compression, old.compression_opts
            del f[name]
            f.create_dataset(name, data=data, maxshape=(None, data.shape[1]),
                             chunks=(chunks[0], data.shape[1]) if chunks else True,
                             compression=compression, compression_opts=level, shuffle=True)
        f.attrs["layout"] = json.dumps(layout)
        options = json.loads(f.attrs["sim_options"])
        options["task"].update(action_mode="relative", relative_step=step)
        f.attrs["sim_options"] = json.dumps(options)
    return {"rows": int(len(relative)), "state_size": layout["size"],
            "clipped_share": float((np.abs(wanted) > 1.0).mean())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src", type=Path, help="the teacher's file (absolute actions)")
    parser.add_argument("dst", type=Path, help="where to write the relative-action copy")
    parser.add_argument("--step", type=float, default=0.05,
                        help="the student's relative_step")
    args = parser.parse_args(argv)
    print(json.dumps(to_relative(args.src, args.dst, args.step)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
