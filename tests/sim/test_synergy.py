"""The adaptive-synergy tendon law: equilibria, and the under-actuated hand in PyBullet."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest
from lookahead_rh8d.synergy import AdaptiveSynergy

from .conftest import make_batch

UPPER = np.array([1.57, 1.57, 1.0])


def law() -> AdaptiveSynergy:
    return AdaptiveSynergy([0, 0, 0], UPPER, 2000.0, 0.1, 0.0035, 0.25)


def test_equilibrium_has_zero_torque_and_full_command_closes_fully() -> None:
    s = law()
    np.testing.assert_allclose(s.free_equilibrium(np.array([1.0])), UPPER)
    np.testing.assert_allclose(s.free_equilibrium(np.array([0.0])), 0.0)
    q = s.free_equilibrium(np.array([0.5]))
    assert np.all(q < UPPER) and np.all(q > 0)
    np.testing.assert_allclose(s.torques(s.motor_positions(np.array([0.5])), q), 0.0,
                               atol=1e-12)
    # each joint's motor target is where its own torque vanishes: at equilibrium, itself
    target, force = s.motor_commands(s.motor_positions(np.array([0.5])), q)
    np.testing.assert_allclose(target, q, atol=1e-12)
    np.testing.assert_allclose(force, s.force_margin)


def test_blocked_proximal_raises_the_tension_on_the_others() -> None:
    s = law()
    theta = s.motor_positions(np.array([0.5]))
    free = s.free_equilibrium(np.array([0.5]))
    blocked = free.copy()
    blocked[0] = 0.1
    # with the proximal held back the tendon is tighter: the others feel a closing torque
    tau = s.torques(theta, blocked)
    assert tau[0] > 0 and tau[1] > 0 and tau[2] > 0
    assert s.tension(theta, blocked)[0] > s.tension(theta, free)[0]
    # a slack tendon (command 0) only springs the joints back open
    np.testing.assert_allclose(s.torques(np.zeros(1), free), -0.1 * free)


def _tendon_run(command: float, block_proximal: float | None, steps: int) -> np.ndarray:
    batch = make_batch(actuation="under", reset_joint_noise=0.0)
    sim = batch.physics.sims[0]
    batch.reset(seed=0)
    pb.resetBasePositionAndOrientation(sim.obj, [0.0, 0.5, 2.0], [0, 0, 0, 1],
                                       physicsClientId=sim.cid)  # out of the way
    pb.changeDynamics(sim.obj, -1, mass=0.0, physicsClientId=sim.cid)
    action = np.array([0.0, -1.0 + 2 * 0.6 / 1.3854] + [2 * command - 1] * 4)
    proximal = sim.joints[5]  # index_proximal
    state = np.zeros(sim.state_size)
    for _ in range(steps):
        sim.apply(action)
        for _ in range(sim.options.substeps):
            sim._tendon_motors()
            if block_proximal is not None:  # an obstacle holding the proximal phalanx
                pb.setJointMotorControl2(sim.hand, proximal, pb.POSITION_CONTROL,
                                         targetPosition=block_proximal, force=50.0,
                                         physicsClientId=sim.cid)
            pb.stepSimulation(physicsClientId=sim.cid)
    sim.read(state)
    batch.close()
    return state[:17]


def test_free_finger_closes_fully_within_a_third_of_a_second() -> None:
    q = _tendon_run(1.0, None, steps=20)  # 20 control steps = 0.33 s
    upper = np.array([0.8, 1.57, 0.4] + [1.57, 1.57, 1.0] * 4)
    np.testing.assert_allclose(q[2:], upper, atol=0.03)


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
