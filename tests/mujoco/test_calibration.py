"""Calibration against PyBullet: step responses of the free hand's position servos.

Each engine starts the hand at mid-range with the object far away and holds one random
action for 40 control steps (2/3 s); the joint trajectories are compared step by step.
Tolerance: at most 0.05 rad apart at any step and joint, 0.02 rad on average. PyBullet's
motors reach 1.8-2 rad/s, MuJoCo's ramped servos 2 rad/s with a lag of a few ms, which is
where the largest gaps come from; both settle on the target.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb
from lookahead_rh8d import rh8d

from .conftest import make_batch as mujoco_batch

STEPS = 40


def _pybullet_response(q0: np.ndarray, action: np.ndarray) -> np.ndarray:
    from lookahead_pybullet.options import PyBulletOptions
    from lookahead_pybullet.plugin import _builder

    physics = _builder(PyBulletOptions(reset_joint_noise=0.0))(1)
    sim = physics.sims[0]
    pb.resetBasePositionAndOrientation(sim.obj, [0.0, 0.5, 2.0], [0, 0, 0, 1],
                                       physicsClientId=sim.cid)
    pb.changeDynamics(sim.obj, -1, mass=0.0, physicsClientId=sim.cid)
    for j, q in zip(sim.joints, q0):
        pb.resetJointState(sim.hand, j, q, 0.0, physicsClientId=sim.cid)
    sim.set_position_targets(q0)
    state = np.zeros(sim.state_size)
    out = []
    for _ in range(STEPS):
        sim.apply(action)
        sim.simulate()
        sim.read(state)
        out.append(state[:17].copy())
    physics.close()
    return np.array(out)


def _mujoco_response(q0: np.ndarray, action: np.ndarray) -> np.ndarray:
    batch = mujoco_batch(reset_joint_noise=0.0)
    physics = batch.physics
    physics.reset(0, q0, np.array([0.0, 0.5, 2.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    state = np.zeros((1, batch.task.layout.size), dtype=np.float32)
    out = []
    for _ in range(STEPS):
        physics.step(np.array([0]), action[None], state)
        out.append(state[0, :17].copy())
    batch.close()
    return np.array(out)


def test_free_hand_step_responses_match_pybullets() -> None:
    lower, upper = map(np.asarray, rh8d.joint_limits())
    q0 = (lower + upper) / 2.0
    rng = np.random.default_rng(0)
    for _ in range(2):
        action = rng.uniform(-1, 1, 17)
        gap = np.abs(_pybullet_response(q0, action) - _mujoco_response(q0, action))
        assert gap.max() < 0.05, gap.max(axis=0)
        assert gap.mean() < 0.02, gap.mean()
