"""Carry a trained ppo policy onto a hand with more joints or a wider network, to warm-start
training there.

``train-policy --init-from`` refuses a run whose layout differs from the task's. When the
new task only adds entries (``--set wrist_adduction=true`` appends a joint to
``joint_pos``, ``joint_vel`` and ``prev_action``, and an action), this script writes a
run directory that ``--init-from`` accepts: the source checkpoint's networks widened
(``lookahead_ppo.widen``: old inputs and actions keep their weights, new inputs get zero
weights, new actions start at mid-range), the new layout, and the source config with the
new simulator options. The widened policy acts as the source did, the new joints held
at mid-range, until training moves them.

    python examples/tools/widen_policy.py RUN --out runs/widened \\
        [--checkpoint last] --set wrist_adduction=true
    lookahead train-policy --config RUN/config.yaml --set sim.options.wrist_adduction=true \\
        --init-from runs/widened ...

``--policy-set trunk_units=[512,256,128]`` (or ``head_units``, ``critic_units``) also
grows the hidden layers, layer for layer: the old units keep their weights, the new ones
start with fresh incoming and zero outgoing weights, so the widened policy still acts as
the source did (``lookahead_ppo.widen``). Train it with the written config, which holds
the new sizes:

    python examples/tools/widen_policy.py RUN --out runs/wide \
        --policy-set 'trunk_units=[512,256,128]'
    lookahead train-policy --config runs/wide/config.yaml --init-from runs/wide ...

A task with fewer joints (``--set wrist_adduction=false`` on a run of the 18-joint hand)
narrows the policy instead: the fixed joint's position, velocity and previous action are
read as 0 (the joint held at 0 rad, mid-range) and folded into the first layers' biases,
so the narrowed policy acts as the source did with that joint held still.

The observation of the in-hand task is ``state ++ goal ++ goal difference``
(``InHandTask.observe``); the script refuses other tasks.
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import torch
import yaml
from pydantic import ValidationError

from lookahead_cli import layouts, registry
from lookahead_cli.artifacts import read_run_config
from lookahead_cli.config import deep_merge, format_validation_error, nest, parse_set
from lookahead_cli.errors import UserError
from lookahead_cli.runs import require_run_dir
from lookahead_cli.training import find_resume_checkpoint

#: The ppo options ``--policy-set`` may change: the network's hidden sizes.
NETWORK_KEYS = ("trunk_units", "head_units", "critic_units")

#: What ``InHandTask.observe`` appends to the state: the goal and the goal difference.
OBS_TAIL = 8


def observation_map(old: layouts.FullLayout, new: layouts.FullLayout) -> list[int | None]:
    """For each entry of the new task's observation, the old observation's entry it is."""
    state = layouts.embedding(old.state, new.state)
    return state + [old.state.size + i for i in range(OBS_TAIL)]


def action_map(old_size: int, new_size: int) -> list[int | None]:
    """Old actions first, in order; the new ones after them."""
    return [i if i < old_size else None for i in range(new_size)]


#: State components a narrowed task may shrink: a fixed joint's entries, held at 0.
JOINT_COMPONENTS = ("joint_pos", "joint_vel", "prev_action", "command")


def kept_entries(old: layouts.FullLayout, new: layouts.FullLayout) -> list[int]:
    """For a task with fewer joints: for each new observation entry, the old one it is.

    Raises:
        UserError: the new task lacks something other than a joint's entries.
    """
    where = layouts.embedding(new.state, old.state)  # for each old entry, its new index
    names = [name for name, size in old.state.components for _ in range(size)]
    for i, j in enumerate(where):
        if j is None and names[i] not in JOINT_COMPONENTS:
            raise UserError(f"the new task lacks {names[i]}: only a joint's entries "
                            f"({', '.join(JOINT_COMPONENTS)}) can be dropped")
    keep = [0] * new.state.size
    for i, j in enumerate(where):
        if j is not None:
            keep[j] = i
    return keep + [old.state.size + i for i in range(OBS_TAIL)]


def widen_run(run: Path, checkpoint: str, sets: list[str], out: Path,
              policy_sets: list[str] | None = None) -> layouts.FullLayout:
    """Write ``out`` (config.yaml, layout.json, policy/) from ``run``'s checkpoint widened
    to the task ``sets`` (simulator options) make and the network ``policy_sets``
    (ppo options) describe; returns the new layout."""
    from lookahead_ppo import checkpoint as ckpt
    from lookahead_ppo.config import PPOOptions
    from lookahead_ppo.widen import narrow, widen

    config = read_run_config(require_run_dir(run, "RUN"))
    source = find_resume_checkpoint(run, "RUN") if checkpoint == "last" else \
        run / "checkpoints" / checkpoint
    if not source.is_dir():
        raise UserError(f"{run} has no checkpoint {checkpoint!r}")
    old = layouts.read_run_layout(run)
    if old is None or old.task != "InHandTask":
        raise UserError(f"{run}: needs a layout.json of the in-hand task")
    options = copy.deepcopy(config["sim"]["options"])
    for item in sets:
        parts, value = parse_set(item)
        options = deep_merge(options, nest(parts, value))
    sim = registry.load("simulator", config["sim"]["name"])
    try:
        sim_options = sim.Options.model_validate(options)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, "sim.options")) from exc
    task = sim.make_task(sim_options)
    new = layouts.FullLayout.of_task(task, config["sim"]["name"])
    if new.task != "InHandTask" or task.obs_size != new.state.size + OBS_TAIL:
        raise UserError("the new task is not the in-hand task")
    model, ppo_options, _meta = ckpt.read_policy(source, torch.device("cpu"))
    policy = copy.deepcopy(config["policy"].get("options") or {})
    for item in policy_sets or []:
        parts, value = parse_set(item)
        if parts[0] not in NETWORK_KEYS:
            raise UserError(f"--policy-set {item}: only {', '.join(NETWORK_KEYS)} (network "
                            "sizes) can be set here; other options go to train-policy --set")
        policy = deep_merge(policy, nest(parts, value))
    network = {k: policy[k] for k in NETWORK_KEYS if k in policy}
    old_actions, new_actions = int(old.action_size or 0), int(task.action_size)
    try:
        wide_options = PPOOptions.model_validate({**ppo_options.model_dump(), **network})
        if new_actions < old_actions:  # a joint fixed: drop its entries, held at 0
            if policy_sets:
                raise UserError("--policy-set: narrow the task and widen the network in "
                                "two runs of this script")
            wide = narrow(model, ppo_options, kept_entries(old, new), list(range(new_actions)),
                          torch.zeros(model.obs_size))
        else:
            wide = widen(model, ppo_options, observation_map(old, new),
                         action_map(old_actions, new_actions), wide_options)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, "policy.options")) from exc
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    out.mkdir(parents=True, exist_ok=True)
    ckpt.write_directory(out / "policy", ckpt.policy_files(wide, wide_options))
    layouts.write_run_layout(out, new)
    config["sim"]["options"] = options
    config["policy"]["options"] = policy
    (out / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return new


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a train-policy run directory (ppo)")
    parser.add_argument("--checkpoint", default="last", help="checkpoint under RUN/checkpoints")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help="simulator option of the new task (repeatable)")
    parser.add_argument("--policy-set", dest="policy_sets", action="append", default=[],
                        metavar="KEY=VALUE", help="ppo option of the widened network: "
                        "trunk_units, head_units or critic_units, as wide or wider (repeatable)")
    parser.add_argument("--out", type=Path, required=True, help="directory to write")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        new = widen_run(args.run, args.checkpoint, args.sets, args.out, args.policy_sets)
    except UserError as exc:
        parser.error(str(exc))
    print(f"wrote {args.out}: {new.describe()}", file=sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
