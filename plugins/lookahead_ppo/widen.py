"""Carry a trained actor-critic onto a larger observation, action or network (net surgery).

When a task gains inputs and actions (a joint that was fixed becomes actuated, say),
the trained networks can still be the start: every input the old task had keeps its
weights and its normaliser statistics, every new input gets zero weights (so it changes
nothing until training moves them), every old action keeps its rows, and every new
action starts at a mean of 0 (mid-range) with the old actions' average std.

The hidden layers can grow as well (``new_options`` with wider ``trunk_units``,
``head_units`` or ``critic_units`` of the same depth): every old unit keeps its weights,
every new unit gets freshly initialised incoming weights and zero outgoing weights, so
it computes something from the start but changes no output until PPO's gradients reach
its outgoing weights (which they do at once: the new units' activations are not zero).
The old units read nothing from the new ones, so the widened policy computes exactly
what the old one did.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .config import PPOOptions
from .modules import ActorCritic

#: For each entry of a new vector, the old entry it is (``None``: a new entry).
EntryMap = Sequence[int | None]


def _index(mapping: EntryMap, old_size: int, what: str) -> tuple[list[int], list[int]]:
    """``(new positions, old positions)`` of the mapped entries; checks the mapping."""
    new_pos = [i for i, j in enumerate(mapping) if j is not None]
    old_pos = [int(mapping[i]) for i in new_pos]  # type: ignore[arg-type]
    if sorted(old_pos) != list(range(old_size)):
        raise ValueError(f"{what} mapping must place each of the {old_size} old entries "
                         "exactly once")
    return new_pos, old_pos


def _grown(old: int, new: int) -> list[int | None]:
    """A hidden layer of ``old`` units grown to ``new``: old units first, then new ones."""
    return [i if i < old else None for i in range(new)]


def _layer_maps(old_sizes: Sequence[int], new_sizes: Sequence[int], what: str
                ) -> list[list[int | None]]:
    if len(old_sizes) != len(new_sizes) or any(n < o for o, n in zip(old_sizes, new_sizes)):
        raise ValueError(f"{what}: {list(new_sizes)} must have as many layers as "
                         f"{list(old_sizes)}, each at least as wide")
    return [_grown(o, n) for o, n in zip(old_sizes, new_sizes)]


def _copy_linear(old: nn.Linear, new: nn.Linear, rows: EntryMap, cols: EntryMap,
                 fresh_rows: str) -> None:
    """Old weights into their new places; old rows read zero from new columns.

    ``fresh_rows``: ``"init"`` keeps the new layer's own initialisation for new rows (a
    new hidden unit), ``"zero"`` zeroes them (a new output).
    """
    r_new, r_old = _index(rows, old.out_features, "layer output")
    c_new, c_old = _index(cols, old.in_features, "layer input")
    w, b = new.weight, new.bias
    if fresh_rows == "zero":
        w.zero_()
        b.zero_()
    w[r_new] = 0.0
    w[torch.tensor(r_new)[:, None], torch.tensor(c_new)[None, :]] = \
        old.weight[torch.tensor(r_old)[:, None], torch.tensor(c_old)[None, :]]
    b[r_new] = old.bias[r_old]


def _copy_mlp(old: nn.Sequential, new: nn.Sequential, maps: list[EntryMap],
              last_fresh: str) -> None:
    """``maps``: the entry maps of the MLP's input, each hidden layer and its output."""
    old_lin = [m for m in old if isinstance(m, nn.Linear)]
    new_lin = [m for m in new if isinstance(m, nn.Linear)]
    for k, (a, b) in enumerate(zip(old_lin, new_lin)):
        _copy_linear(a, b, maps[k + 1], maps[k],
                     last_fresh if k == len(old_lin) - 1 else "init")


def _copy_statistics(model: ActorCritic, out: ActorCritic, obs_new: Sequence[int],
                     obs_old: Sequence[int]) -> None:
    """The normalisers and reward scale of ``model`` into ``out``: observation statistics
    of each shared entry (old position ``obs_old[k]`` to new ``obs_new[k]``), a new entry
    starting at mean 0 and variance 1."""
    for name, default in (("mean", 0.0), ("var", 1.0)):
        buffer = getattr(out.obs_norm, name)
        buffer.fill_(default)
        buffer[list(obs_new)] = getattr(model.obs_norm, name)[list(obs_old)]
    out.obs_norm.count.copy_(model.obs_norm.count)
    out.value_norm.load_state_dict(model.value_norm.state_dict())
    out.reward_scale.copy_(model.reward_scale)


def widen(model: ActorCritic, options: PPOOptions, obs_map: EntryMap, action_map: EntryMap,
          new_options: PPOOptions | None = None) -> ActorCritic:
    """A new :class:`ActorCritic` for ``len(obs_map)`` inputs, ``len(action_map)``
    actions and ``new_options``' network sizes that computes what ``model`` does on the
    entries they share.

    Args:
        model: the trained networks.
        options: their options (network sizes, std mode).
        obs_map: for each new observation entry, the old entry it is (``None``: new).
        action_map: for each new action entry, the old action it is (``None``: new).
        new_options: the widened network's options (``None``: ``options``); its hidden
            sizes may be larger than ``options``', layer for layer.

    Raises:
        ValueError: a mapping that drops or repeats an old entry, or hidden sizes that
            are smaller, of another depth, or of another std or value mode.
    """
    new_options = options if new_options is None else new_options
    if (new_options.std_mode, new_options.value_network) != (options.std_mode,
                                                             options.value_network):
        raise ValueError("widening keeps the std mode and the value network's kind")
    obs_new, obs_old = _index(obs_map, model.obs_size, "observation")
    act_new, act_old = _index(action_map, model.action_size, "action")
    trunk = _layer_maps(options.trunk_units, new_options.trunk_units, "trunk_units")
    heads = _layer_maps(options.head_units, new_options.head_units, "head_units")
    out = ActorCritic(len(obs_map), len(action_map), new_options)
    fresh = [i for i, j in enumerate(action_map) if j is None]
    with torch.no_grad():
        _copy_mlp(model.trunk, out.trunk, [obs_map, *trunk], "init")
        head_maps = [trunk[-1], *heads, action_map]
        _copy_mlp(model.mu_head, out.mu_head, head_maps, "zero")
        if model.std_mode == "head":
            _copy_mlp(model.std_head, out.std_head, head_maps, "zero")
            if fresh:
                out.std_head[-1].bias[fresh] = model.std_head[-1].bias.mean()
        else:
            out.log_std.zero_()
            out.log_std[act_new] = model.log_std[act_old]
            if fresh:
                out.log_std[fresh] = model.log_std.mean()
        if model.shared_value:
            _copy_linear(model.value_head, out.value_head, [0], trunk[-1], "zero")
        else:
            critic = _layer_maps(options.critic_units or options.trunk_units,
                                 new_options.critic_units or new_options.trunk_units,
                                 "critic_units")
            _copy_mlp(model.critic, out.critic, [obs_map, *critic, [0]], "zero")
        _copy_statistics(model, out, obs_new, obs_old)
    return out.eval()


def narrow(model: ActorCritic, options: PPOOptions, obs_keep: Sequence[int],
           action_keep: Sequence[int], held: torch.Tensor) -> ActorCritic:
    """A smaller :class:`ActorCritic` for a task that lost inputs and actions which the
    old one had but which are now constant (a joint that was actuated is fixed).

    The kept inputs and actions keep their weights; each dropped input's contribution at
    its constant value is folded into the first layers' biases, so the narrowed networks
    compute what the old ones did whenever the dropped inputs held those values.

    Args:
        model: the trained networks.
        options: their options.
        obs_keep: for each new observation entry, the old entry it is.
        action_keep: for each new action, the old action it is.
        held: ``[model.obs_size]`` raw observation values; only the dropped entries are
            read (the values those inputs have now: 0 for a joint fixed at 0 rad).

    Raises:
        ValueError: an index out of range or repeated.
    """
    for keep, size, what in ((obs_keep, model.obs_size, "observation"),
                             (action_keep, model.action_size, "action")):
        if len(set(keep)) != len(keep) or any(not 0 <= i < size for i in keep):
            raise ValueError(f"{what} entries to keep must be distinct indices below {size}")
    dropped = [i for i in range(model.obs_size) if i not in set(obs_keep)]
    out = ActorCritic(len(obs_keep), len(action_keep), options)
    keep, acts = torch.tensor(list(obs_keep)), torch.tensor(list(action_keep))
    with torch.no_grad():
        held_n = model.normalize_obs(held.reshape(1, -1).to(torch.float32))[0]
        firsts = [(model.trunk[0], out.trunk[0])]
        if not model.shared_value:
            firsts.append((model.critic[0], out.critic[0]))
        for old, new in firsts:
            new.weight.copy_(old.weight[:, keep])
            new.bias.copy_(old.bias + old.weight[:, dropped] @ held_n[dropped])
        rest = [(a, b) for a, b in zip(model.modules(), out.modules())
                if isinstance(a, nn.Linear)
                and all(a is not o for o, _ in firsts)]
        heads = {id(model.mu_head[-1])}
        if model.std_mode == "head":
            heads.add(id(model.std_head[-1]))
        for a, b in rest:
            rows = acts if id(a) in heads else torch.arange(a.out_features)
            b.weight.copy_(a.weight[rows])
            b.bias.copy_(a.bias[rows])
        if model.std_mode != "head":
            out.log_std.copy_(model.log_std[acts])
        _copy_statistics(model, out, list(range(len(obs_keep))), list(obs_keep))
    return out.eval()
