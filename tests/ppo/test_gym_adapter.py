"""The gymnasium adapter honours the VectorEnv contract."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from lookahead_gym.plugin import GymOptions, GymSimulator

from lookahead_cli import registry
from lookahead_cli.errors import UserError


def test_registered_as_the_gym_simulator():
    assert isinstance(registry.load("simulator", "gym"), GymSimulator)


def test_task_of_pendulum():
    task = GymSimulator().make_task(GymOptions(env_id="Pendulum-v1"))
    assert (task.obs_size, task.action_size, task.goal_size) == (3, 1, 0)
    state = torch.randn(4, 3)
    assert torch.equal(task.observe(state, torch.zeros(4, 0)), state)
    assert not task.success(state, torch.zeros(4, 0)).any()
    with pytest.raises(UserError, match="planner needs a task with a reward model"):
        task.reward(state, torch.zeros(4, 1), state, torch.zeros(4, 0))


def test_same_step_autoreset_final_state_and_episode_stats():
    env = GymSimulator().make_env(GymOptions(max_episode_steps=5), num_envs=2, seed=3)
    ref = gym.make("Pendulum-v1", max_episode_steps=5)
    state, goal = env.reset(seed=3)
    obs, _ = ref.reset(seed=3)
    np.testing.assert_allclose(state[0], obs, rtol=1e-6)
    assert goal.shape == (2, 0)
    total = 0.0
    for t in range(5):
        res = env.step(np.full((2, 1), 0.5, dtype=np.float32))
        # actions in [-1, 1] map onto Pendulum's [-2, 2] torque
        obs, r, te, tr, _ = ref.step(np.array([1.0], dtype=np.float32))
        total += r
        assert res.reward[0] == pytest.approx(r, rel=1e-5)
        if t < 4:
            assert not res.truncated.any()
            np.testing.assert_allclose(res.state[0], obs, rtol=1e-5)
            assert np.isnan(res.info["episode_return"]).all()
    assert res.truncated.all() and not res.terminated.any()
    np.testing.assert_allclose(res.info["final_state"][0], obs, rtol=1e-5)
    assert not np.allclose(res.state[0], obs)  # already the next episode
    assert res.info["episode_return"][0] == pytest.approx(total, rel=1e-5)
    assert res.info["episode_length"][0] == 5
    env.close()


def test_same_seed_same_trajectories():
    def run(seed):
        env = GymSimulator().make_env(GymOptions(), num_envs=3, seed=seed)
        s, _ = env.reset(seed=seed)
        out = [s]
        rng = np.random.default_rng(0)
        for _ in range(10):
            out.append(env.step(rng.uniform(-1, 1, (3, 1))).state)
        env.close()
        return np.stack(out)

    np.testing.assert_array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_non_box_space_and_unknown_id_are_user_errors():
    with pytest.raises(UserError, match="needs Box spaces"):
        GymSimulator().make_task(GymOptions(env_id="CartPole-v1"))
    with pytest.raises(UserError, match="gymnasium cannot make it"):
        GymSimulator().make_task(GymOptions(env_id="NoSuchEnv-v0"))
