"""What slows a fresh tendon command's first steps: the tendon joints' quadratic damping
(the default) and the tendon motors' filtered and ramped drives (options
tendon_joint_quadratic_damping, tendon_timeconst, tendon_ramp_time; docs/simulator.md,
Fall rate)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from lookahead_mujoco.options import MuJoCoOptions
from lookahead_mujoco.scene import build_model, holding_motor_positions, synergy_of
from pydantic import ValidationError

from .conftest import make_batch

FAR = np.array([0.0, 0.5, 2.0])  # the object out of the way
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
CLOSE = np.array([0.0, -1.0 + 2 * 0.6 / 1.3854] + [1.0] * 4)  # every tendon fully pulled


def _closing(steps: int, **options) -> tuple[np.ndarray, np.ndarray]:
    """Tendon motor positions and the largest tendon-joint speed after each of ``steps``
    control steps of a full closure from the open hand."""
    batch = make_batch(actuation="under", reset_joint_noise=0.0, **options)
    physics = batch.physics
    physics.reset(0, np.zeros(17), FAR, IDENTITY)
    state = np.zeros((1, batch.task.layout.size), dtype=np.float32)
    motors, speeds = [], []
    for _ in range(steps):
        physics.step(np.array([0]), CLOSE[None], state)
        motors.append(physics.datas[0].act[physics.scene.tendon_act].copy())
        speeds.append(np.abs(state[0, 17:34][physics.tendon_joints]).max())
    batch.close()
    return np.array(motors), np.array(speeds)


def test_one_tendon_drive_at_a_time() -> None:
    with pytest.raises(ValidationError):
        MuJoCoOptions(actuation="under", tendon_timeconst=0.05, tendon_ramp_time=0.2)


def test_direct_drive_has_no_tendon_state() -> None:
    scene = build_model(MuJoCoOptions(actuation="under", tendon_ramp_time=0.0))
    assert scene.tendon_act.size == 0 and scene.tendon_rate.size == 0
    assert scene.model.na == len(scene.servo_joints)


def test_ramped_motor_moves_at_its_rate_to_the_command() -> None:
    ramp = 0.2
    options = MuJoCoOptions(actuation="under", tendon_ramp_time=ramp)
    theta_max = synergy_of(options).theta_max
    steps = math.ceil(ramp / options.control_dt) + 2
    motors, _ = _closing(steps, tendon_ramp_time=ramp)
    travel = np.diff(np.vstack([np.zeros(4), motors]), axis=0)
    assert (travel <= theta_max * options.control_dt / ramp * (1 + 1e-9)).all()
    np.testing.assert_allclose(motors[0], theta_max * options.control_dt / ramp, rtol=1e-9)
    np.testing.assert_allclose(motors[-1], theta_max, rtol=1e-9)


def test_filtered_motor_follows_a_first_order_lag() -> None:
    tc = 0.05
    options = MuJoCoOptions(actuation="under", tendon_timeconst=tc)
    scene = build_model(options)
    assert (scene.model.actuator_dyntype[-4:] == mujoco.mjtDyn.mjDYN_FILTEREXACT).all()
    motors, _ = _closing(3, tendon_timeconst=tc)
    theta_max = synergy_of(options).theta_max
    for k in range(3):
        t = (k + 1) * options.control_dt
        np.testing.assert_allclose(motors[k], theta_max * (1 - math.exp(-t / tc)), rtol=1e-6)


#: the drive before: linear joint damping only, the motor at its command at once
LINEAR = dict(tendon_joint_damping=0.03, tendon_joint_quadratic_damping=0.0)


def test_quadratic_damping_is_on_the_tendon_joints_only() -> None:
    options = MuJoCoOptions(actuation="under")
    assert options.tendon_joint_quadratic_damping > 0
    scene = build_model(options)
    m = scene.model
    poly = m.dof_dampingpoly[:, 0]
    tendon = scene.dof[_tendon_joints()]
    np.testing.assert_allclose(poly[tendon], options.tendon_joint_quadratic_damping)
    np.testing.assert_allclose(m.dof_damping[tendon], options.tendon_joint_damping)
    others = np.setdiff1d(np.arange(m.nv), tendon)
    np.testing.assert_array_equal(poly[others], 0.0)
    full = build_model(MuJoCoOptions(actuation="full")).model
    np.testing.assert_array_equal(full.dof_dampingpoly, 0.0)


def _tendon_joints() -> np.ndarray:
    from lookahead_rh8d import rh8d
    from lookahead_rh8d.actuation import TENDONS

    return np.array([rh8d.ACTUATED_JOINTS.index(n) for t in TENDONS for n in t])


def test_quadratic_damping_brakes_the_first_steps_of_a_closure() -> None:
    _, linear = _closing(3, **LINEAR)
    _, braked = _closing(3)  # the defaults
    assert linear[0] > 15.0  # the linearly damped finger jumps (~20 rad/s)
    assert braked.max() < 0.6 * linear[0]


def test_ramp_slows_the_first_steps_of_a_closure() -> None:
    _, direct = _closing(3, **LINEAR)
    _, ramped = _closing(3, tendon_ramp_time=0.3, tendon_joint_damping=0.01,
                         tendon_joint_quadratic_damping=0.0)
    assert direct[0] > 15.0
    assert ramped.max() < 6.0


def test_holding_motor_positions_invert_the_free_equilibrium() -> None:
    synergy = synergy_of(MuJoCoOptions(actuation="under"))
    command = np.array([0.1, 0.3, 0.5, 0.7])  # below the closure's limits
    q = synergy.free_equilibrium(command)
    np.testing.assert_allclose(holding_motor_positions(synergy, q),
                               synergy.motor_positions(command), rtol=1e-9)
    np.testing.assert_array_equal(holding_motor_positions(synergy, np.zeros_like(q)), 0.0)


def test_reset_puts_the_motors_where_they_hold_the_fingers() -> None:
    batch = make_batch(actuation="under", reset_joint_noise=0.0, tendon_ramp_time=0.2)
    physics = batch.physics
    synergy = physics.scene.synergy
    command = np.full(4, 0.5)
    q = np.zeros(17)
    q[physics.tendon_joints] = synergy.free_equilibrium(command)
    physics.reset(0, q, FAR, IDENTITY)
    hold = np.array([0.0, -1.0 + 2 * 0.6 / 1.3854] + [0.0] * 4)  # tendon command 0.5
    state = np.zeros((1, batch.task.layout.size), dtype=np.float32)
    for _ in range(10):
        physics.step(np.array([0]), hold[None], state)
    batch.close()
    np.testing.assert_allclose(state[0, :17][physics.tendon_joints],
                               q[physics.tendon_joints], atol=0.01)
