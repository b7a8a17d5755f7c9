"""The adaptive-synergy law through MuJoCo's fixed tendons and tendon actuators."""

from __future__ import annotations

import numpy as np
import pytest
from lookahead_rh8d import rh8d
from lookahead_rh8d.actuation import TENDONS

from .conftest import make_batch

TENDON_JOINTS = [rh8d.ACTUATED_JOINTS.index(n) for t in TENDONS for n in t]


def _tendon_run(command: float, block_proximal: float | None, steps: int) -> np.ndarray:
    batch = make_batch(actuation="under", reset_joint_noise=0.0)
    physics = batch.physics
    if block_proximal is not None:  # an obstacle holding the index's proximal phalanx
        jid = physics.model.joint("index_proximal").id
        physics.model.jnt_range[jid] = [0.0, block_proximal]
    q0 = np.zeros(17)
    physics.reset(0, q0, np.array([0.0, 0.5, 2.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    action = np.array([0.0, -1.0 + 2 * 0.6 / 1.3854] + [2 * command - 1] * 4)
    state = np.zeros((1, batch.task.layout.size), dtype=np.float32)
    for _ in range(steps):
        physics.step(np.array([0]), action[None], state)
    batch.close()
    return state[0, :17].astype(np.float64)


def test_tendon_coefficients_are_the_laws_moment_arms() -> None:
    batch = make_batch(actuation="under")
    scene = batch.physics.scene
    model = scene.model
    assert model.ntendon == 4 and model.nu == 6
    data = batch.physics.datas[0]
    q = np.linspace(0.1, 0.5, 17)
    data.qpos[scene.qpos] = q
    import mujoco

    mujoco.mj_forward(model, data)
    pulled = np.bincount(scene.synergy.tendon, weights=scene.synergy.r * q[TENDON_JOINTS],
                         minlength=4)
    np.testing.assert_allclose(data.ten_length, pulled, rtol=1e-9)
    # a tendon cannot push: the actuators' force range is [0, inf)
    assert (model.actuator_forcerange[2:, 0] == 0).all()
    batch.close()


def test_free_finger_closes_fully_within_a_third_of_a_second() -> None:
    q = _tendon_run(1.0, None, steps=20)  # 20 control steps = 0.33 s
    upper = np.array([0.8, 1.57, 0.4] + [1.57, 1.57, 1.0] * 4)
    np.testing.assert_allclose(q[2:], upper, atol=0.03)


def test_free_finger_settles_at_the_laws_equilibrium() -> None:
    from lookahead_mujoco.options import MuJoCoOptions
    from lookahead_mujoco.scene import synergy_of

    q = _tendon_run(0.5, None, steps=90)
    expected = synergy_of(MuJoCoOptions()).free_equilibrium(np.full(4, 0.5))
    np.testing.assert_allclose(q[TENDON_JOINTS], expected, atol=0.02)


def test_blocked_proximal_lets_the_distal_joints_keep_closing() -> None:
    free = _tendon_run(0.5, None, steps=45)
    blocked = _tendon_run(0.5, 0.2, steps=45)
    assert blocked[5] == pytest.approx(0.2, abs=0.02)
    assert free[5] > 0.8
    # middle and distal of the index close further than on the free finger
    assert blocked[6] > free[6] + 0.15
    assert blocked[7] > free[7] + 0.1
    # the other fingers are unaffected
    np.testing.assert_allclose(blocked[8:11], free[8:11], atol=0.02)
