"""Training episodes that start where a teacher stood shortly before it reached a goal.

A teacher's transitions (``train-policy --demos``, e.g. the ``cem`` search through the
``oracle`` model) pass through states a policy rarely reaches from a spawn: on the
paper's 17-joint hand, the cube held tilted on its way to a uniform goal. With
``demo_starts.share`` above 0 the simulator starts that share of training episodes from
one of the states the teacher passed through within ``lookback`` control steps before a
goal it reached, with that goal (the starts of Nair et al. 2018; the backward
curriculum of Salimans and Chen 2018 begins at the end of a demonstration). Later goals
of the episode are drawn as usual. Evaluation, collection and planning start from
spawns.

:func:`reached_goal_rows` finds the rows; the training stage hands them to a simulator
with the :class:`~lookahead_cli.contracts.StartStateEnv` capability.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from ..config import Options


class DemoStartOptions(Options):
    """Training episodes started from a teacher's states before its successes."""

    share: float = Field(
        0.0, ge=0, lt=1, description="Share of training episodes that start from a state "
        "of --demos shortly before the teacher reached a goal, with that goal, episode "
        "by episode at random (0: off). Needs --demos and a simulator that can set its "
        "copies to a state.",
    )
    lookback: int = Field(
        200, gt=0, description="Start states lie at most this many control steps before "
        "the step in which the teacher reached its goal (and after it reached the one "
        "before): 200 steps are 3.3 s at the hand's 60 Hz.",
    )


def reached_goal_rows(goal: np.ndarray, starts: np.ndarray, lengths: np.ndarray,
                      lookback: int) -> np.ndarray:
    """Rows of a transition table from which the teacher went on to reach the goal in
    force there within ``lookback`` steps.

    A goal counts as reached at row ``t`` of an episode when the goal of row ``t + 1``
    differs (a new goal is drawn right after a success); a row qualifies when it lies at
    most ``lookback`` rows before such a ``t`` and no goal change lies between them.

    Args:
        goal: ``[N, G]`` goal in force during each row's step.
        starts: ``[E]`` first row of each episode.
        lengths: ``[E]`` rows of each episode.
        lookback: the most rows before a success a row may lie.

    Returns:
        ``[M]`` int64 row indices, ascending.
    """
    rows: list[np.ndarray] = []
    for s, n in zip(np.asarray(starts, np.int64), np.asarray(lengths, np.int64)):
        g = goal[s:s + n]
        if n < 2:
            continue
        reached = np.flatnonzero(np.any(g[1:] != g[:-1], axis=1))  # relative rows t
        first = 0  # the first row of the pursuit of the current goal
        for t in reached:
            lo = max(first, int(t) - lookback)
            rows.append(np.arange(s + lo, s + t + 1, dtype=np.int64))
            first = int(t) + 1
    return np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
