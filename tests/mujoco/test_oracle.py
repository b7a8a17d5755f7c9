"""MuJoCo as the ``oracle`` dynamics plugin's transition function."""

from __future__ import annotations

import numpy as np
from lookahead_mujoco.options import MuJoCoOptions
from lookahead_mujoco.plugin import MuJoCoSimulator

from lookahead_cli.contracts import TransitionOracle
from tests.fakes.hands import real_transitions

SIM = MuJoCoSimulator()


def test_mujoco_offers_the_oracle_capability() -> None:
    assert isinstance(SIM, TransitionOracle)


def test_oracle_predicts_real_transitions_far_better_than_no_change() -> None:
    for options in (MuJoCoOptions(), MuJoCoOptions(actuation="under",
                                                   task={"include_angular_velocity": True})):
        state, action, nxt = real_transitions(SIM, options)
        oracle = SIM.make_oracle(options)
        pred = oracle.next_states(state, action)
        oracle.close()
        layout = SIM.make_task(options).layout
        err_oracle = np.sqrt(np.mean((pred - nxt) ** 2))
        err_still = np.sqrt(np.mean((state - nxt) ** 2))
        assert err_oracle < 0.1 * err_still, (err_oracle, err_still)
        np.testing.assert_array_equal(pred[:, layout.slice("prev_action")], action)


def test_oracle_rows_are_independent_of_their_order_and_batch() -> None:
    state, action, _ = real_transitions(SIM, MuJoCoOptions(), steps=6)
    oracle = SIM.make_oracle(MuJoCoOptions())
    forward = oracle.next_states(state, action)
    backward = oracle.next_states(state[::-1].copy(), action[::-1].copy())[::-1]
    single = np.concatenate([oracle.next_states(state[i:i + 1], action[i:i + 1])
                             for i in range(len(state))])
    oracle.close()
    np.testing.assert_array_equal(forward, backward)
    np.testing.assert_array_equal(forward, single)


def test_with_the_servos_setpoints_in_the_state_the_oracle_steps_exactly_as_the_env() -> None:
    # The servos' setpoints are MuJoCo's own memory (they ramp at max_joint_velocity):
    # guessed, the oracle mispredicts the cube's angular velocity; loaded from the state
    # (include_setpoints), it repeats the environment's step up to float32 rounding.
    errors = {}
    for setpoints in (False, True):
        options = MuJoCoOptions(task={"include_angular_velocity": True,
                                      "include_setpoints": setpoints})
        state, action, nxt = real_transitions(SIM, options, steps=20)
        oracle = SIM.make_oracle(options)
        pred = oracle.next_states(state, action)
        oracle.close()
        errors[setpoints] = float(np.abs(pred - nxt).max())
        layout = SIM.make_task(options).layout
        assert layout.has("servo_setpoint") == setpoints
    assert errors[True] < 1e-3 < errors[False], errors
