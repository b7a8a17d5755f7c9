"""Selection rules: from scored imagined trajectories to one action per real state."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class Selection:
    """The action a selection rule chose for each real state.

    Attributes:
        action: ``[B, A]`` the chosen actions.
        elites: ``[B, E]`` indices (into ``N``) of the trajectories it used, best first.
    """

    action: torch.Tensor
    elites: torch.Tensor


def elite_mean(returns: torch.Tensor, first_actions: torch.Tensor, elites: int) -> Selection:
    """The mean first action of the ``elites`` trajectories with the largest returns.

    Args:
        returns: ``[B, N]`` returns of the trajectories.
        first_actions: ``[B, N, A]`` their first actions.
        elites: ``E``, how many of the best to average (1 <= E <= N).

    Returns:
        The actions ``[B, A]`` and the elite indices ``[B, E]``, best first.

    Raises:
        ValueError: ``E`` out of range.
    """
    if not 1 <= elites <= returns.shape[1]:
        raise ValueError(f"need 1 <= E <= N; got E={elites} N={returns.shape[1]}")
    index = torch.topk(returns, elites, dim=1, sorted=True).indices
    picked = torch.gather(
        first_actions, 1, index.unsqueeze(-1).expand(-1, -1, first_actions.shape[-1])
    )
    return Selection(picked.mean(dim=1), index)


def softmax_mean(returns: torch.Tensor, first_actions: torch.Tensor, temperature: float,
                 report: int = 1) -> Selection:
    """The first actions averaged with weights ``softmax(z / temperature)``, where ``z`` is
    each return in units of the spread of its state's ``N`` returns (MPPI's exponential
    weighting, made independent of the returns' scale).

    Where ``elite_mean`` acts on the few best-rated samples, whose advantage is partly the
    value's error on noisy proposals, every trajectory contributes here: a large
    ``temperature`` gives the plain mean of the N first actions, a small one the best.

    Args:
        returns: ``[B, N]`` returns (``-inf`` for diverged trajectories: weight 0; a state
            whose returns are all ``-inf`` averages all N alike).
        first_actions: ``[B, N, A]`` their first actions.
        temperature: ``> 0``, in standard deviations of the state's returns.
        report: how many trajectory indices to report, largest weight first.

    Returns:
        The weighted actions ``[B, A]`` and the ``report`` heaviest indices ``[B, report]``.

    Raises:
        ValueError: a temperature that is not positive, or ``report`` out of range.
    """
    if not temperature > 0:
        raise ValueError(f"need temperature > 0; got {temperature}")
    if not 1 <= report <= returns.shape[1]:
        raise ValueError(f"need 1 <= report <= N; got {report} N={returns.shape[1]}")
    finite = torch.isfinite(returns)
    clean = torch.where(finite, returns, torch.zeros_like(returns))
    count = finite.sum(dim=1, keepdim=True).clamp_min(1)
    mean = clean.sum(dim=1, keepdim=True) / count
    spread = (((clean - mean) * finite) ** 2).sum(dim=1, keepdim=True) / count
    logits = (clean - mean) / (temperature * spread.sqrt().clamp_min(1e-8))
    logits = torch.where(finite, logits, torch.full_like(logits, -torch.inf))
    logits = torch.where(finite.any(dim=1, keepdim=True), logits, torch.zeros_like(logits))
    weights = torch.softmax(logits, dim=1)
    action = (weights.unsqueeze(-1) * first_actions).sum(dim=1)
    index = torch.topk(weights, report, dim=1, sorted=True).indices
    return Selection(action, index)
