"""The servos' options: velocity feed-forward and damping ratio (docs/simulator.md)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from lookahead_mujoco.options import MuJoCoOptions
from lookahead_mujoco.scene import build_model

from .conftest import make_batch

FAR = np.array([0.0, 0.5, 2.0])  # the object out of the way
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize("actuation", ["full", "under"])
def test_feedforward_is_one_gain_kv_actuator_per_servo_within_the_force_limit(
        actuation) -> None:
    plain = build_model(MuJoCoOptions(actuation=actuation, velocity_feedforward=False))
    scene = build_model(MuJoCoOptions(actuation=actuation, velocity_feedforward=True))
    m, servos = scene.model, len(scene.servo_joints)
    assert plain.feedforward.size == 0 and m.nu == plain.model.nu + servos
    servo_ids = np.arange(servos)
    np.testing.assert_array_equal(m.actuator_trnid[scene.feedforward, 0],
                                  m.actuator_trnid[servo_ids, 0])
    # gain kv (the servo's own), no bias, no dynamics: force = kv x ramp velocity
    np.testing.assert_allclose(m.actuator_gainprm[scene.feedforward, 0],
                               -m.actuator_biasprm[servo_ids, 2])
    assert (m.actuator_biastype[scene.feedforward] == mujoco.mjtBias.mjBIAS_NONE).all()
    assert (m.actuator_dyntype[scene.feedforward] == mujoco.mjtDyn.mjDYN_NONE).all()
    # the servo's force limit holds for the joint's total
    joints = m.actuator_trnid[servo_ids, 0]
    assert m.jnt_actfrclimited[joints].all()
    np.testing.assert_allclose(m.jnt_actfrcrange[joints], m.actuator_forcerange[servo_ids])
    np.testing.assert_array_equal(scene.servo_lag, 0.0)
    pm = plain.model
    np.testing.assert_allclose(plain.servo_lag, -pm.actuator_biasprm[servo_ids, 2]
                               / pm.actuator_gainprm[servo_ids, 0])


def test_feedforward_takes_the_servos_control_and_the_total_force_is_limited() -> None:
    batch = make_batch(reset_joint_noise=0.0, velocity_feedforward=True)
    physics, scene = batch.physics, batch.physics.scene
    physics.reset(0, physics.lower.copy(), FAR, IDENTITY)
    ctrl = physics.controls(np.array([0]), np.ones((1, 17)))
    np.testing.assert_array_equal(ctrl[0, scene.feedforward], ctrl[0, :17])
    np.testing.assert_allclose(ctrl[0, :17], batch.options.max_joint_velocity)
    # a setpoint far ahead of the joint: the servo alone saturates, the sum stays at it
    d = physics.datas[0]
    d.act[scene.servo_act] = physics.upper
    d.ctrl[:] = ctrl[0]
    mujoco.mj_forward(physics.model, d)
    force = np.abs(d.qfrc_actuator[scene.dof])
    limits = np.full(17, batch.options.finger_force)
    limits[0] = batch.options.wrist_force
    assert (force <= limits + 1e-9).all()
    assert (force > 0.99 * limits).sum() >= 15  # the widest joints are at the limit
    batch.close()


def _trail(**options) -> tuple[float, float]:
    """Mean gap between the servo setpoints and the joints moving at the ramp's speed,
    and the gap the servo equation predicts (``servo_lag`` x 2 rad/s)."""
    batch = make_batch(reset_joint_noise=0.0, **options)
    physics = batch.physics
    predicted = float(physics.scene.servo_lag.mean() * batch.options.max_joint_velocity)
    physics.reset(0, physics.lower.copy(), FAR, IDENTITY)
    state = np.zeros((1, batch.task.layout.size), dtype=np.float32)
    gaps = []
    for step in range(12):  # 0.2 s at 2 rad/s: 0.4 rad, short of every joint's range
        physics.step(np.array([0]), np.ones((1, 17)), state)
        if step >= 4:
            gaps.append(np.abs(physics.setpoint[0] - state[0, :17]).mean())
    batch.close()
    return float(np.mean(gaps)), predicted


def test_feedforward_removes_the_servos_trail_behind_the_ramp() -> None:
    plain, predicted = _trail(velocity_feedforward=False)
    fed, none = _trail(velocity_feedforward=True)
    assert plain == pytest.approx(predicted, rel=0.3)  # kv / kp x 2 rad/s
    assert none == 0.0 and fed < 0.2 * plain, (fed, plain)


def test_damping_ratio_sets_each_servos_kv_from_its_joints_inertia() -> None:
    def kv_of(options: MuJoCoOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        scene = build_model(options)
        m = scene.model
        return -m.actuator_biasprm[:17, 2], m.dof_M0[scene.dof], scene.servo_lag

    kv, inertia, lag = kv_of(MuJoCoOptions(servo_dampratio=1.0))
    # critical damping, 2 sqrt(kp I), of the joint's inertia with the chain beyond it
    # held (dof_M0; MuJoCo reflects it with the chain free, a little less)
    kp = np.full(17, 10.0)
    kp[0] = 200.0
    ratio = kv / (2.0 * np.sqrt(kp * inertia))
    assert ((ratio > 0.7) & (ratio <= 1.0 + 1e-9)).all(), ratio
    np.testing.assert_allclose(lag, kv / kp)
    np.testing.assert_allclose(kv_of(MuJoCoOptions(servo_dampratio=2.0))[0], 2.0 * kv)
