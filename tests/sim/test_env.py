"""The vector env against lookahead_cli.contracts, and the gymnasium form."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from lookahead_pybullet.options import PyBulletOptions
from lookahead_pybullet.plugin import PyBulletSimulator

from lookahead_cli import registry

SIM = PyBulletSimulator()


def rollout(env, actions, seed):
    """States, goals and step results of a rollout from ``reset(seed)``."""
    state, goal = env.reset(seed)
    out = []
    for a in actions:
        res = env.step(a)
        out.append((state, goal, a, res))
        state, goal = res.state, res.goal
    return out


def test_reported_reward_equals_task_reward_through_successes_and_resets() -> None:
    # a loose tolerance and a short fall distance make successes, new goals and resets
    # frequent; a short time limit adds truncations
    opts = PyBulletOptions(task={"success_tolerance": 1.6, "fall_distance": 0.03,
                                 "max_episode_steps": 12})
    env = SIM.make_env(opts, 3, seed=0)
    task = SIM.make_task(opts)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1.3, 1.3, (40, 3, 17)).astype(np.float32)  # some outside [-1, 1]
    seen = {"success": 0, "terminated": 0, "truncated": 0, "new_goal": 0}
    for state, goal, a, res in rollout(env, actions, seed=4):
        clipped = torch.from_numpy(np.clip(a, -1, 1))
        expected = task.reward(torch.from_numpy(state), clipped,
                               torch.from_numpy(res.info["final_state"]),
                               torch.from_numpy(goal)).numpy()
        np.testing.assert_allclose(res.reward, expected, atol=1e-5, rtol=0)
        succ = task.success(torch.from_numpy(res.info["final_state"]),
                            torch.from_numpy(goal)).numpy()
        np.testing.assert_array_equal(res.info["success"], succ)
        np.testing.assert_array_equal(
            res.terminated, task.fallen(torch.from_numpy(res.info["final_state"])).numpy())
        done = res.terminated | res.truncated
        seen["success"] += int(res.info["success"].sum())
        seen["terminated"] += int(res.terminated.sum())
        seen["truncated"] += int(res.truncated.sum())
        seen["new_goal"] += int((res.info["success"] & ~done
                                 & np.any(res.goal != goal, axis=1)).sum())
    env.close()
    assert all(v > 0 for v in seen.values()), seen


def test_step_result_follows_the_contract() -> None:
    opts = PyBulletOptions(task={"max_episode_steps": 5})
    env = SIM.make_env(opts, 2, seed=3)
    assert env.num_envs == 2 and env.max_episode_steps == 5
    assert env.control_dt == pytest.approx(4 / 240)
    assert env.layout.size == 61 and env.task.action_size == 17
    state, goal = env.reset()
    assert state.shape == (2, 61) and state.dtype == np.float32
    assert goal.shape == (2, 4) and goal.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(goal, axis=1), 1.0, atol=1e-5)
    returns = np.zeros(2)
    hold = state[:, env.layout.slice("prev_action")]
    for _ in range(5):
        res = env.step(hold)
        returns += res.reward
        assert res.state.shape == (2, 61) and res.reward.dtype == np.float32
        assert res.terminated.dtype == bool and res.truncated.dtype == bool
        assert set(res.info) == {"final_state", "success", "episode_return", "episode_length",
                                 "episode_successes"}
        done = res.terminated | res.truncated
        for key in ("episode_return", "episode_length", "episode_successes"):
            assert np.isnan(res.info[key][~done]).all()
            assert not np.isnan(res.info[key][done]).any()
        np.testing.assert_array_equal(res.info["final_state"][~done], res.state[~done])
    # the 5th step truncates both episodes: statistics filled, state is a new episode
    assert res.truncated.all() and not res.terminated.any()
    np.testing.assert_array_equal(res.info["episode_length"], [5, 5])
    np.testing.assert_allclose(res.info["episode_return"], returns, rtol=1e-5)
    assert not np.allclose(res.info["final_state"], res.state)
    np.testing.assert_array_equal(res.state[:, env.layout.slice("joint_vel")], 0.0)
    with pytest.raises(ValueError):
        env.step(np.zeros((2, 6)))
    env.close()
    with pytest.raises(RuntimeError):
        env.step(hold)


def test_same_seed_same_trajectories_and_workers_do_not_matter() -> None:
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1, 1, (25, 2, 6)).astype(np.float32)
    opts = PyBulletOptions(actuation="under", object="egg")
    one = SIM.make_env(opts, 2, seed=11)
    a = rollout(one, actions, seed=5)
    b = rollout(one, actions, seed=6)
    c = rollout(one, actions, seed=5)  # reseeding an env that already ran
    one.close()
    two = SIM.make_env(opts.model_copy(update={"num_workers": 2}), 2, seed=11)
    assert two.num_workers == 2
    d = rollout(two, actions, seed=5)
    two.close()

    def states(run):
        return np.stack([r[3].state for r in run])

    np.testing.assert_array_equal(states(a), states(c))
    np.testing.assert_array_equal(states(a), states(d))
    np.testing.assert_array_equal(np.stack([r[3].reward for r in a]),
                                  np.stack([r[3].reward for r in d]))
    assert np.abs(states(a) - states(b)).max() > 1e-3
    assert a[0][0].shape == (2, 50)


def test_render_gives_an_rgb_frame_with_the_scene() -> None:
    env = SIM.make_env(PyBulletOptions(), 1, seed=0)
    env.reset()
    frame = env.render(0, 96, 64)
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image
    with pytest.raises(IndexError):
        env.render(1)
    env.close()


@pytest.mark.filterwarnings("ignore:.*infinity:UserWarning")
def test_gymnasium_single_env_passes_check_env() -> None:
    from gymnasium.utils.env_checker import check_env

    env = SIM.make_gym_env(PyBulletOptions(task={"max_episode_steps": 20}),
                           render_mode="rgb_array")
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (69,) and env.action_space.shape == (17,)
    obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert np.isfinite(reward) and "success" in info
    env.close()


def test_plugin_is_registered_and_describes_itself() -> None:
    factory = registry.load("simulator", "pybullet")
    assert isinstance(factory, PyBulletSimulator)
    assert factory.plugin_label is not None and "'pybullet'" in factory.plugin_label
    opts = PyBulletOptions(object="parallelepiped", actuation="under", density=4, size=1.5)
    assert SIM.describe(opts) == {"object": "parallelepiped", "actuation": "under",
                                  "density": 4.0, "size": 1.5}
    task = SIM.make_task(opts)
    assert task.layout.size == 50 and task.action_size == 6 and task.obs_size == 58
    assert SIM.make_task(PyBulletOptions(task={"include_angular_velocity": True})) \
        .layout.size == 64


def test_bad_options_are_one_line_user_errors() -> None:
    from lookahead_cli.errors import UserError

    with pytest.raises(UserError, match="density"):
        SIM.make_task({"density": -1})
    with pytest.raises(UserError, match="object"):
        SIM.make_task({"object": "sphere"})
    with pytest.raises(UserError, match="num_envs"):
        SIM.make_env(PyBulletOptions(), 0, seed=0)


def test_row_groups_step_each_copy_as_a_plain_step_would() -> None:
    # successes, falls and truncations are frequent, so resets and new goals happen
    # inside grouped steps too
    opts = PyBulletOptions(num_workers=2, task={"success_tolerance": 1.6,
                                                "fall_distance": 0.03,
                                                "max_episode_steps": 9})
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (30, 5, 17)).astype(np.float32)
    plain = SIM.make_env(opts, 5, seed=2)
    grouped = SIM.make_env(opts, 5, seed=2)
    try:
        groups = grouped.row_groups(2)
        # blocks [0, 1, 2] and [3, 4]: every group keeps both workers busy
        assert [g.tolist() for g in groups] == [[0, 1, 3], [2, 4]]
        plain.reset(seed=8)
        grouped.reset(seed=8)
        ends = 0
        for a in actions:
            ref = plain.step(a)
            for g, rows in enumerate(groups):
                grouped.step_async(g, a[rows])
            for g, rows in enumerate(groups):
                res = grouped.step_wait(g)
                for name in ("state", "goal", "reward", "terminated", "truncated"):
                    np.testing.assert_array_equal(getattr(res, name),
                                                  getattr(ref, name)[rows])
                for key, value in res.info.items():
                    np.testing.assert_array_equal(value, ref.info[key][rows])
            ends += int((ref.terminated | ref.truncated).sum())
        assert ends > 5
        # one step per group in flight, waited in the order started; plain calls wait
        grouped.step_async(0, actions[0][groups[0]])
        with pytest.raises(RuntimeError, match="already has a step in flight"):
            grouped.step_async(0, actions[0][groups[0]])
        with pytest.raises(RuntimeError, match="still in flight"):
            grouped.step(actions[0])
        grouped.step_async(1, actions[0][groups[1]])
        with pytest.raises(RuntimeError, match="not the next step in flight"):
            grouped.step_wait(1)
        grouped.step_wait(0)
        grouped.step_wait(1)
        assert grouped.step(actions[1]).state.shape == (5, grouped.task.layout.size)
    finally:
        plain.close()
        grouped.close()


def test_one_worker_offers_one_group() -> None:
    env = SIM.make_env(PyBulletOptions(), 3, seed=0)
    try:
        (rows,) = env.row_groups(4)
        assert rows.tolist() == [0, 1, 2]
        env.reset(seed=1)
        env.step_async(0, np.zeros((3, 17), dtype=np.float32))
        assert env.step_wait(0).state.shape == (3, env.task.layout.size)
    finally:
        env.close()


def test_workers_that_spin_or_block_give_the_same_trajectories() -> None:
    actions = np.random.default_rng(4).uniform(-1, 1, (8, 4, 17)).astype(np.float32)
    runs = []
    for spin in (0.0, 3.0):
        env = SIM.make_env(PyBulletOptions(num_workers=2, worker_spin_ms=spin), 4, seed=1)
        try:
            runs.append(np.stack([r[3].state for r in rollout(env, actions, seed=2)]))
        finally:
            env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_without_row_groups_every_row_is_one_group() -> None:
    env = SIM.make_env(PyBulletOptions(num_workers=2), 4, seed=0)
    ref = SIM.make_env(PyBulletOptions(num_workers=2), 4, seed=0)
    try:
        env.reset(seed=1)
        ref.reset(seed=1)
        action = np.random.default_rng(0).uniform(-1, 1, (4, 17)).astype(np.float32)
        env.step_async(0, action)
        np.testing.assert_array_equal(env.step_wait(0).state, ref.step(action).state)
    finally:
        env.close()
        ref.close()
