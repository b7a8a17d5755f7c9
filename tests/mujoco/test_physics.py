"""Physics sanity in MuJoCo (the suite PyBullet passes): resting, sliding off a tilted palm,
reaching joint targets, bounded speeds under random actions."""

from __future__ import annotations

import numpy as np

from .conftest import make_batch

STEPS_PER_S = 60


def _hold_action(batch) -> np.ndarray:
    """The action whose targets are the current (reset) joint positions."""
    return batch.state[0, batch.prev].copy()


def test_object_rests_on_a_level_palm_for_two_seconds() -> None:
    batch = make_batch(reset_joint_noise=0.0, reset_position_noise=0.0,
                       task={"goal_mode": "vertical"})
    batch.reset(seed=1)
    hold = _hold_action(batch)
    sl = batch.task.layout.slices()
    for _ in range(20):  # let the 5 mm drop settle
        out = batch.step(hold[None])
    start = out["state"][0, sl["object_pos"]].copy()
    for _ in range(2 * STEPS_PER_S):
        out = batch.step(hold[None])
        assert not out["terminated"][0]
    end = out["state"][0, sl["object_pos"]]
    assert np.linalg.norm(end - start) < 0.002
    assert abs(end[2] - batch.spawn[2]) < 0.002  # lying on the palm, centred height
    assert np.linalg.norm(out["state"][0, sl["object_linvel"]]) < 0.01
    batch.close()


def test_object_slides_off_a_palm_tilted_past_the_friction_angle_and_resets() -> None:
    # wrist flexion -45 deg (fingertips down) > atan(friction 0.8) = 38.7 deg
    batch = make_batch(reset_joint_noise=0.0, reset_position_noise=0.0,
                       task={"goal_mode": "vertical", "max_episode_steps": 600})
    batch.reset(seed=2)
    tilt = _hold_action(batch)
    tilt[0] = -1.0
    sl = batch.task.layout.slices()
    ended_at = None
    for step in range(3 * STEPS_PER_S):
        out = batch.step(tilt[None])
        if out["terminated"][0]:
            ended_at = step
            break
    assert ended_at is not None, "the object did not fall off the tilted palm"
    final = out["final_state"][0]
    assert np.linalg.norm(final[sl["object_pos"]] - batch.spawn) >= \
        batch.options.task.fall_distance
    assert final[sl["object_pos"]][0] > 0.05  # it left over the fingertips (+x)
    # the episode restarted in the same step: object back near the spawn, level wrist
    new = out["state"][0]
    assert np.linalg.norm(new[sl["object_pos"]][:2] - batch.spawn[:2]) < 1e-3
    assert abs(new[sl["joint_pos"]][0]) < 1e-3
    assert out["episode_length"][0] == ended_at + 1
    batch.close()


def test_object_stays_at_a_tilt_below_the_friction_angle() -> None:
    batch = make_batch(reset_joint_noise=0.0, reset_position_noise=0.0,
                       task={"goal_mode": "vertical"})
    batch.reset(seed=2)
    tilt = _hold_action(batch)
    tilt[0] = -0.5  # 22.5 deg < 38.7 deg
    for _ in range(2 * STEPS_PER_S):
        out = batch.step(tilt[None])
        assert not out["terminated"][0]
    batch.close()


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
