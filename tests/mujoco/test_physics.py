"""Physics sanity in MuJoCo: reaching joint targets, the speed limit, bounded speeds under
random actions (resting and sliding off a tilted palm: tests/sim/test_physics.py, run on
both backends)."""

from __future__ import annotations

import numpy as np

from .conftest import make_batch

STEPS_PER_S = 60


def test_free_joints_reach_their_targets_within_half_a_second() -> None:
    batch = make_batch(reset_joint_noise=0.0)
    batch.reset(seed=3)
    physics = batch.physics
    mid = (physics.lower + physics.upper) / 2
    rng = np.random.default_rng(0)
    state = np.zeros(batch.task.layout.size, dtype=np.float32)
    far = np.array([0.0, 0.5, 2.0])  # the object out of the way
    for _ in range(3):
        # from mid-range every target is at most half a range away: at the facts'
        # 2 rad/s velocity limit even the widest joint (1.57 rad) needs under 0.4 s
        physics.reset(0, mid, far, np.array([0.0, 0.0, 0.0, 1.0]))
        physics.datas[0].qpos[physics.scene.obj_qpos + 2] = 2.0
        action = rng.uniform(-1, 1, 17)
        target = physics.lower + (action + 1) / 2 * (physics.upper - physics.lower)
        for _ in range(STEPS_PER_S // 2):
            physics.step(np.array([0]), action[None], state[None])
        np.testing.assert_allclose(state[:17], target, atol=0.02)
        assert np.abs(state[17:34]).max() < 0.05
    batch.close()


def test_joint_speed_follows_the_velocity_limit() -> None:
    # a full-range command: the servo's setpoint ramps at max_joint_velocity
    batch = make_batch(reset_joint_noise=0.0)
    batch.reset(seed=3)
    physics = batch.physics
    physics.reset(0, physics.lower.copy(), np.array([0.0, 0.5, 2.0]),
                  np.array([0.0, 0.0, 0.0, 1.0]))
    state = np.zeros((1, batch.task.layout.size), dtype=np.float32)
    speeds = []
    for _ in range(10):
        physics.step(np.array([0]), np.ones((1, 17)), state)
        speeds.append(np.abs(state[0, 17:34]).max())
    # the servo lags its ramping setpoint by a few ms, then catches up: up to ~1.3x the
    # limit for a step or two (PyBullet's velocity-constrained motors: exactly 1x)
    assert max(speeds) < 1.35 * batch.options.max_joint_velocity
    assert np.median(speeds) < 1.05 * batch.options.max_joint_velocity
    assert max(speeds) > 0.8 * batch.options.max_joint_velocity
    batch.close()


def test_object_speed_stays_bounded_under_random_actions() -> None:
    for actuation in ("full", "under"):
        batch = make_batch(actuation=actuation, env_ids=(0, 1))
        batch.reset(seed=0)
        rng = np.random.default_rng(0)
        sl = batch.task.layout.slices()
        top = 0.0
        n = batch.task.action_size
        for _ in range(60):
            out = batch.step(rng.uniform(-1, 1, (2, n)))
            top = max(top, float(np.linalg.norm(out["final_state"][:, sl["object_linvel"]],
                                                axis=1).max()))
            assert np.isfinite(out["final_state"]).all()
        assert top < 3.0, (actuation, top)
        batch.close()
