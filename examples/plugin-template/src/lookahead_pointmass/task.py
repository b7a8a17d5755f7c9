"""The point-mass reaching task: pure, batched torch functions (the Task contract)."""

from __future__ import annotations

import torch
from pydantic import Field

from lookahead_cli.config import Options
from lookahead_cli.contracts import StateLayout, Task

LAYOUT = StateLayout((("pos", 2), ("vel", 2), ("prev_action", 2)))


class PointMassTaskOptions(Options):
    """Reward and episode settings of the reaching task."""

    success_radius: float = Field(0.05, gt=0, description="Goal reached within this distance (m).")
    arena: float = Field(1.5, gt=0, description="The episode ends when |x| or |y| exceeds this.")
    reach_bonus: float = Field(1.0, description="Reward added when the goal is reached.")
    action_penalty: float = Field(0.01, ge=0, description="Weight of the L2 action penalty.")
    max_episode_steps: int = Field(100, gt=0, description="Time limit in control steps.")


class PointMassTask(Task):
    """Reach a goal position with a damped point mass; a new goal on every success."""

    layout = LAYOUT
    action_size = 2
    goal_size = 2
    obs_size = LAYOUT.size + 2 + 2

    def __init__(self, options: PointMassTaskOptions) -> None:
        self.options = options

    def observe(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return torch.cat([state, goal, goal - state[:, 0:2]], dim=-1)

    def reward(self, state, action, next_state, goal):
        dist = torch.linalg.vector_norm(next_state[:, 0:2] - goal, dim=-1)
        r = -dist - self.options.action_penalty * action.pow(2).sum(-1)
        return r + self.options.reach_bonus * self.success(next_state, goal).to(r.dtype)

    def success(self, state, goal):
        return torch.linalg.vector_norm(state[:, 0:2] - goal, dim=-1) < self.options.success_radius

    def fallen(self, state):
        return state[:, 0:2].abs().amax(-1) > self.options.arena

    def describe(self):
        return self.options.model_dump()
