"""The MuJoCo vector env against lookahead_cli.contracts, and the gymnasium form."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from lookahead_mujoco.options import MuJoCoOptions
from lookahead_mujoco.physics import rotation_matrix, to_mujoco_quat, to_task_quat
from lookahead_mujoco.plugin import MuJoCoSimulator

from lookahead_cli import registry

SIM = MuJoCoSimulator()


def rollout(env, actions, seed):
    """States, goals and step results of a rollout from ``reset(seed)``."""
    state, goal = env.reset(seed)
    out = []
    for a in actions:
        res = env.step(a)
        out.append((state, goal, a, res))
        state, goal = res.state, res.goal
    return out


def test_quaternions_convert_in_one_place_and_match_the_rotation() -> None:
    q = np.array([0.1, -0.5, 0.3, 0.8])
    q /= np.linalg.norm(q)
    wxyz = to_mujoco_quat(q)
    np.testing.assert_array_equal(wxyz, [q[3], q[0], q[1], q[2]])
    np.testing.assert_array_equal(to_task_quat(wxyz), q)
    import mujoco

    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, wxyz)
    np.testing.assert_allclose(rotation_matrix(q), mat.reshape(3, 3), atol=1e-12)


@pytest.mark.parametrize("actuation", ["full", "under"])
def test_reported_reward_equals_task_reward_through_successes_and_resets(actuation) -> None:
    # a loose tolerance and a short fall distance make successes, new goals and resets
    # frequent; a short time limit adds truncations
    opts = MuJoCoOptions(actuation=actuation, task={"success_tolerance": 1.6,
                                                    "fall_distance": 0.03,
                                                    "max_episode_steps": 12})
    env = SIM.make_env(opts, 3, seed=0)
    task = SIM.make_task(opts)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1.3, 1.3, (40, 3, task.action_size)).astype(np.float32)
    seen = {"success": 0, "terminated": 0, "truncated": 0, "new_goal": 0}
    for state, goal, a, res in rollout(env, actions, seed=4):
        clipped = torch.from_numpy(np.clip(a, -1, 1))
        final = torch.from_numpy(res.info["final_state"])
        expected = task.reward(torch.from_numpy(state), clipped, final,
                               torch.from_numpy(goal)).numpy()
        np.testing.assert_allclose(res.reward, expected, atol=1e-5, rtol=0)
        np.testing.assert_array_equal(res.info["success"],
                                      task.success(final, torch.from_numpy(goal)).numpy())
        np.testing.assert_array_equal(res.terminated, task.fallen(final).numpy())
        done = res.terminated | res.truncated
        seen["success"] += int(res.info["success"].sum())
        seen["terminated"] += int(res.terminated.sum())
        seen["truncated"] += int(res.truncated.sum())
        seen["new_goal"] += int((res.info["success"] & ~done
                                 & np.any(res.goal != goal, axis=1)).sum())
    env.close()
    assert all(v > 0 for v in seen.values()), seen


def test_step_result_follows_the_contract_with_pybullets_layout() -> None:
    from lookahead_pybullet.plugin import PyBulletSimulator

    opts = MuJoCoOptions(task={"max_episode_steps": 5})
    env = SIM.make_env(opts, 2, seed=3)
    assert env.num_envs == 2 and env.max_episode_steps == 5
    assert env.control_dt == pytest.approx(4 / 240)
    pb_task = PyBulletSimulator().make_task({"task": {"max_episode_steps": 5}})
    assert env.layout.slices() == pb_task.layout.slices()
    assert env.task.describe() == pb_task.describe()
    state, goal = env.reset()
    assert state.shape == (2, 61) and state.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(goal, axis=1), 1.0, atol=1e-5)
    quat = state[:, env.layout.slice("object_quat")]
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-5)
    returns = np.zeros(2)
    hold = state[:, env.layout.slice("prev_action")]
    for _ in range(5):
        res = env.step(hold)
        returns += res.reward
        assert res.state.shape == (2, 61) and res.reward.dtype == np.float32
        assert set(res.info) == {"final_state", "success", "episode_return", "episode_length",
                                 "episode_successes"}
    assert res.truncated.all() and not res.terminated.any()
    np.testing.assert_array_equal(res.info["episode_length"], [5, 5])
    np.testing.assert_allclose(res.info["episode_return"], returns, rtol=1e-5)
    np.testing.assert_array_equal(res.state[:, env.layout.slice("joint_vel")], 0.0)
    with pytest.raises(ValueError):
        env.step(np.zeros((2, 6)))
    env.close()


def test_angular_velocity_is_reported_in_the_world_frame() -> None:
    opts = MuJoCoOptions(task={"include_angular_velocity": True})
    env = SIM.make_env(opts, 1, seed=0)
    state, _ = env.reset(seed=0)
    assert state.shape == (1, 64)
    physics = env._local.physics
    d = physics.datas[0]
    d.qvel[physics.scene.obj_dof + 3:physics.scene.obj_dof + 6] = [0.0, 0.0, 2.0]  # body z
    import mujoco

    mujoco.mj_forward(physics.model, d)
    row = np.zeros(64, dtype=np.float32)
    physics.read(0, row)
    quat = row[env.layout.slice("object_quat")]
    expected = rotation_matrix(quat) @ np.array([0.0, 0.0, 2.0])
    np.testing.assert_allclose(row[env.layout.slice("object_angvel")], expected, atol=1e-5)
    env.close()


def test_same_seed_same_trajectories_and_workers_do_not_matter() -> None:
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1, 1, (25, 3, 6)).astype(np.float32)
    opts = MuJoCoOptions(actuation="under", object="egg",
                         task={"fall_distance": 0.03, "max_episode_steps": 10})
    one = SIM.make_env(opts, 3, seed=11)
    a = rollout(one, actions, seed=5)
    b = rollout(one, actions, seed=6)
    c = rollout(one, actions, seed=5)  # reseeding an env that already ran
    one.close()
    two = SIM.make_env(opts.model_copy(update={"num_workers": 2}), 3, seed=11)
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
    assert a[0][0].shape == (3, 50)
    assert sum(int((r[3].terminated | r[3].truncated).sum()) for r in a) > 0


@pytest.mark.filterwarnings("ignore:.*infinity:UserWarning")
def test_gymnasium_single_env_passes_check_env() -> None:
    from gymnasium.utils.env_checker import check_env

    env = SIM.make_gym_env(MuJoCoOptions(task={"max_episode_steps": 20}))
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (69,) and env.action_space.shape == (17,)
    obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert np.isfinite(reward) and "success" in info
    env.close()


def test_plugin_is_registered_and_describes_itself() -> None:
    factory = registry.load("simulator", "mujoco")
    assert isinstance(factory, MuJoCoSimulator) or factory is MuJoCoSimulator or \
        isinstance(factory(), MuJoCoSimulator)
    opts = MuJoCoOptions(object="parallelepiped", actuation="under", density=4, size=1.5)
    assert SIM.describe(opts) == {"object": "parallelepiped", "actuation": "under",
                                  "density": 4.0, "size": 1.5}
    task = SIM.make_task(opts)
    assert task.layout.size == 50 and task.action_size == 6 and task.obs_size == 58


def test_bad_options_are_one_line_user_errors() -> None:
    from lookahead_cli.errors import UserError

    with pytest.raises(UserError, match="density"):
        SIM.make_task({"density": -1})
    with pytest.raises(UserError, match="solver"):
        SIM.make_task({"solver": "Gauss"})
    with pytest.raises(UserError, match="num_envs"):
        SIM.make_env(MuJoCoOptions(), 0, seed=0)
