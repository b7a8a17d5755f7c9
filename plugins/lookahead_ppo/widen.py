"""Carry a trained actor-critic onto a larger observation and action (net surgery).

When a task gains inputs and actions (a joint that was fixed becomes actuated, say),
the trained networks can still be the start: every input the old task had keeps its
weights and its normaliser statistics, every new input gets zero weights (so it changes
nothing until training moves them), every old action keeps its rows, and every new
action starts at a mean of 0 (mid-range) with the old actions' average std. The widened
policy acts as the old one did, with the new joints held at mid-range, until PPO's
gradients reach the new weights.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from .config import PPOOptions
from .modules import ActorCritic


def _index(mapping: Sequence[int | None], old_size: int, what: str) -> tuple[list[int], list[int]]:
    """``(new positions, old positions)`` of the mapped entries; checks the mapping."""
    new_pos = [i for i, j in enumerate(mapping) if j is not None]
    old_pos = [int(mapping[i]) for i in new_pos]  # type: ignore[arg-type]
    if sorted(old_pos) != list(range(old_size)):
        raise ValueError(f"{what} mapping must place each of the {old_size} old entries "
                         "exactly once")
    return new_pos, old_pos


def widen(model: ActorCritic, options: PPOOptions, obs_map: Sequence[int | None],
          action_map: Sequence[int | None]) -> ActorCritic:
    """A new :class:`ActorCritic` for ``len(obs_map)`` inputs and ``len(action_map)``
    actions that computes what ``model`` does on the entries they share.

    Args:
        model: the trained networks.
        options: their options (network sizes, std mode).
        obs_map: for each new observation entry, the old entry it is (``None``: new).
        action_map: for each new action entry, the old action it is (``None``: new).

    Raises:
        ValueError: a mapping that drops or repeats an old entry.
    """
    obs_new, obs_old = _index(obs_map, model.obs_size, "observation")
    act_new, act_old = _index(action_map, model.action_size, "action")
    out = ActorCritic(len(obs_map), len(action_map), options)
    old, new = model.state_dict(), out.state_dict()
    fresh = [i for i, j in enumerate(action_map) if j is None]
    with torch.no_grad():
        for key, value in old.items():
            target = new[key]
            if target.shape == value.shape:
                target.copy_(value)
        for first in ("trunk.0", "critic.0"):
            if f"{first}.weight" in old:
                w = new[f"{first}.weight"]
                w.zero_()
                w[:, obs_new] = old[f"{first}.weight"][:, obs_old]
        for buffer, default in (("obs_norm.mean", 0.0), ("obs_norm.var", 1.0)):
            new[buffer].fill_(default)
            new[buffer][obs_new] = old[buffer][obs_old]
        heads = ["mu_head"] + (["std_head"] if model.std_mode == "head" else [])
        for head in heads:
            last = len(getattr(out, head)) - 1
            w, b = new[f"{head}.{last}.weight"], new[f"{head}.{last}.bias"]
            w.zero_()
            b.zero_()
            w[act_new] = old[f"{head}.{last}.weight"][act_old]
            b[act_new] = old[f"{head}.{last}.bias"][act_old]
            if head == "std_head" and fresh:
                b[fresh] = old[f"{head}.{last}.bias"].mean()
        if model.std_mode != "head":
            new["log_std"][act_new] = old["log_std"][act_old]
            if fresh:
                new["log_std"][fresh] = old["log_std"].mean()
    out.load_state_dict(new)
    return out.eval()
