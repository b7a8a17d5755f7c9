"""Plugins that return wrongly shaped arrays fail with one line naming the plugin."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lookahead_cli.checks import checked_dynamics, checked_env
from lookahead_cli.contracts import DynamicsModel, StateLayout, StepResult, Task, VectorEnv
from lookahead_cli.errors import UserError

LAYOUT = StateLayout((("x", 3), ("prev_action", 2)))


class TinyTask(Task):
    layout = LAYOUT
    action_size = 2
    goal_size = 1
    obs_size = 6

    def observe(self, state, goal):
        return torch.cat([state, goal], -1)

    def reward(self, state, action, next_state, goal):
        return -next_state[:, 0]

    def success(self, state, goal):
        return state[:, 0] > 1

    def fallen(self, state):
        return state[:, 0] < -1


class BadEnv(VectorEnv):
    num_envs = 4
    task = TinyTask()
    max_episode_steps = 10
    control_dt = 0.1

    def __init__(self, state_cols=5):
        self.state_cols = state_cols

    def reset(self, seed=None):
        return np.zeros((4, self.state_cols), np.float32), np.zeros((4, 1), np.float32)

    def step(self, action):
        z = np.zeros(4, np.float32)
        return StepResult(np.zeros((4, 5), np.float32), np.zeros((4, 1), np.float32),
                          np.zeros((4, 1), np.float32), z > 0, z > 0)


def test_good_reset_passes_and_bad_shapes_name_the_plugin():
    env = checked_env(BadEnv(), "simulator plugin 'bad' (bad-dist 0.1)")
    state, goal = env.reset()
    assert state.shape == (4, 5)
    with pytest.raises(UserError) as err:
        env.step(np.zeros((4, 2), np.float32))
    assert "simulator plugin 'bad' (bad-dist 0.1) returned step() reward of shape [4, 1]" in str(
        err.value)
    with pytest.raises(UserError, match=r"reset\(\) state of shape \[4, 7\], expected \[4, 5\]"):
        checked_env(BadEnv(7), "simulator plugin 'bad'").reset()


def test_dynamics_prediction_shape():
    class Shrinks(DynamicsModel):
        layout = LAYOUT
        action_size = 2

        def predict(self, state, action):
            return state[:, :3]

        def save(self, directory):
            pass

    model = checked_dynamics(Shrinks(), "dynamics plugin 'shrink'")
    with pytest.raises(UserError, match="dynamics plugin 'shrink' returned predict"):
        model.predict(torch.zeros(8, 5), torch.zeros(8, 2))
