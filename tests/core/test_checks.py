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


BAD_SIM = '''
import numpy as np
import torch
from lookahead_cli.config import Options
from lookahead_cli.contracts import SimulatorPlugin, StateLayout, StepResult, Task, VectorEnv


class T(Task):
    layout = StateLayout((("x", 3),))
    action_size = 1
    goal_size = 0
    obs_size = 3

    def observe(self, state, goal):
        return state

    def reward(self, state, action, next_state, goal):
        return next_state[:, 0]

    def success(self, state, goal):
        return state[:, 0] > 9

    def fallen(self, state):
        return state[:, 0] < -9


class Env(VectorEnv):
    max_episode_steps = 10
    control_dt = 0.1

    def __init__(self, n):
        self.num_envs, self.task = n, T()

    def reset(self, seed=None):
        return np.zeros((self.num_envs, 4), np.float32), np.zeros((self.num_envs, 0), np.float32)

    def step(self, action):
        raise RuntimeError("never reached")


class BadShapeSim(SimulatorPlugin):
    Options = Options
    summary = "returns states one value too long"

    def make_task(self, options):
        return T()

    def make_env(self, options, num_envs, seed):
        return Env(num_envs)
'''


def test_wrong_shapes_from_a_plugin_give_one_line_naming_it(install_dist):
    from typer.testing import CliRunner

    from lookahead_cli.cli import app

    eps = {"lookahead.simulators": {"badshape": "badshape_mod:BadShapeSim"}}
    install_dist("bad-shape", "0.1", eps, {"badshape_mod": BAD_SIM})
    result = CliRunner().invoke(app, ["train-policy", "--sim", "badshape", "--steps", "64",
                                      "--num-envs", "2", "--set", "keep_transitions=false"])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in result.output
    assert ("simulator plugin 'badshape' (bad-shape 0.1) returned reset() state of shape [2, 4], "
            "expected [2, 3]") in lines[0]


class GoodEnv(BadEnv):
    def step(self, action):
        z = np.zeros(4, np.float32)
        return StepResult(np.zeros((4, 5), np.float32), np.zeros((4, 1), np.float32), z,
                          z > 0, z > 0)


def test_default_row_groups_are_one_synchronous_group():
    env = checked_env(GoodEnv(), "plugin good")
    (rows,) = env.row_groups(3)
    assert rows.tolist() == [0, 1, 2, 3]
    env.step_async(0, np.zeros((4, 2), np.float32))
    with pytest.raises(RuntimeError, match="one group"):
        env.step_async(0, np.zeros((4, 2), np.float32))
    assert env.step_wait(0).state.shape == (4, 5)
    with pytest.raises(RuntimeError, match="no step in flight"):
        env.step_wait(0)
    with pytest.raises(UserError, match="the caller.*group 0's action of shape \\[3, 2\\]"):
        env.step_async(0, np.zeros((3, 2), np.float32))


class OverlappingGroupsEnv(GoodEnv):
    def row_groups(self, parts):
        return [np.array([0, 1, 2]), np.array([2, 3])]


def test_row_groups_that_do_not_split_the_rows_are_a_plugin_error():
    env = checked_env(OverlappingGroupsEnv(), "plugin overlap")
    with pytest.raises(UserError, match="plugin overlap returned row_groups\\(2\\)"):
        env.row_groups(2)


class WorkerEnv(GoodEnv):
    """An environment with one optional capability (worker processes) and an attribute
    no contract declares."""

    undeclared = "private"

    @property
    def worker_pids(self):
        return [101, 102]


def test_wrappers_offer_exactly_the_capabilities_of_what_they_wrap():
    import pickle

    from lookahead_cli.checks import checked_policy
    from lookahead_cli.contracts import (
        CurriculumEnv,
        Discounted,
        OnDevice,
        Policy,
        TrainingOutcome,
        WorkerProcesses,
    )

    env = checked_env(WorkerEnv(), "plugin workers")
    assert isinstance(env, WorkerProcesses) and env.worker_pids == [101, 102]
    assert not isinstance(env, CurriculumEnv)
    with pytest.raises(AttributeError):
        _ = env.undeclared  # nothing undeclared is forwarded
    plain = checked_env(GoodEnv(), "plugin good")
    assert not isinstance(plain, WorkerProcesses)
    assert type(pickle.loads(pickle.dumps(env))) is type(env)

    class Pol(Policy):
        obs_size, action_size = 6, 2
        status, trained_steps, gamma = "stopped", 64, 0.9

        def act(self, obs, deterministic=False):
            return torch.zeros(obs.shape[0], 2)

        def distribution_and_value(self, obs):
            dist = torch.distributions.Normal(torch.zeros(obs.shape[0], 2), 1.0)
            return dist, torch.zeros(obs.shape[0])

        def save(self, directory):
            pass

    policy = checked_policy(Pol(), "plugin pol")
    assert isinstance(policy, TrainingOutcome) and isinstance(policy, Discounted)
    assert (policy.status, policy.trained_steps, policy.gamma) == ("stopped", 64, 0.9)
    assert not isinstance(policy, OnDevice)
