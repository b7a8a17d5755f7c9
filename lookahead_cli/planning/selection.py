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
