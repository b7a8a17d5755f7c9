"""Relative and averaged commands (task options ``action_mode``, ``target_moving_average``)
in both hand backends: the state carries the command, the hand follows it, the rewards
and the oracle agree with the task."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lookahead_cli import registry
from lookahead_cli.plugin_check import SimCheckOptions, check_simulator
from tests.fakes.hands import BACKENDS, make_hand_batch, real_transitions

FILTERS = ({"action_mode": "relative", "relative_step": 0.01},
           {"target_moving_average": 0.5})


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("task", FILTERS)
def test_state_carries_the_command_the_hand_follows(backend, task):
    batch = make_hand_batch(backend, task=task)
    batch.reset(0)
    command = batch.task.layout.slice("command")
    jp = batch.task.layout.slice("joint_pos")
    start = batch.state.copy()
    np.testing.assert_allclose(start[0, command], start[0, batch.task.layout.slice(
        "prev_action")])
    # relative: a full action for 30 steps moves the command by 0.3 only; averaged: the
    # command closes half its gap to a modest action each step
    value = 1.0 if task.get("action_mode") == "relative" else 0.3
    action = np.full((1, batch.task.action_size), value, dtype=np.float32)
    for _ in range(30):
        before = batch.state.copy()
        out = batch.step(action)
        want = batch.task.command(torch.from_numpy(before), torch.from_numpy(action))
        np.testing.assert_allclose(out["final_state"][:, command], want.numpy(), atol=1e-6)
    cmd = out["state"][0, command]
    if value == 1.0:
        np.testing.assert_allclose(cmd, np.minimum(start[0, command] + 0.3, 1.0), atol=1e-5)
    else:
        np.testing.assert_allclose(cmd, 0.3, atol=1e-6)
    # the joints follow the command's targets (not the action's)
    targets = batch.task.joint_targets(torch.from_numpy(cmd[None]))[0].numpy()
    assert float(np.abs(out["state"][0, jp] - targets).mean()) < 0.05
    batch.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_filtered_commands_keep_the_contract(backend):
    factory = registry.load("simulator", backend)
    options = factory.Options(task={"action_mode": "relative",
                                    "target_moving_average": 0.7})
    report = check_simulator(factory, options,
                             SimCheckOptions(num_envs=2, steps=20, determinism_steps=10))
    assert report.ok, report.lines()


@pytest.mark.parametrize("backend", BACKENDS)
def test_oracle_follows_the_filtered_command(backend):
    factory = registry.load("simulator", backend)
    options = factory.Options(task={"action_mode": "relative"})
    state, action, nxt = real_transitions(factory, options, steps=15)
    oracle = factory.make_oracle(options)
    pred = oracle.next_states(state, action)
    oracle.close()
    command = factory.make_task(options).layout.slice("command")
    np.testing.assert_allclose(pred[:, command], nxt[:, command], atol=1e-6)
    err_oracle = np.sqrt(np.mean((pred - nxt) ** 2))
    err_still = np.sqrt(np.mean((state - nxt) ** 2))
    assert err_oracle < 0.2 * err_still, (err_oracle, err_still)


@pytest.mark.parametrize("backend", BACKENDS)
def test_setpoints_in_the_state_keep_the_contract_and_track_the_targets(backend):
    factory = registry.load("simulator", backend)
    options = factory.Options(task={"include_setpoints": True})
    report = check_simulator(factory, options,
                             SimCheckOptions(num_envs=2, steps=20, determinism_steps=10))
    assert report.ok, report.lines()
    batch = make_hand_batch(backend, task={"include_setpoints": True})
    batch.reset(0)
    task = batch.task
    sp, jp = task.layout.slice("servo_setpoint"), task.layout.slice("joint_pos")
    # at a reset the servos hold the reset pose
    np.testing.assert_allclose(batch.state[0, sp], batch.state[0, jp], atol=1e-5)
    action = np.full((1, task.action_size), 0.3, dtype=np.float32)
    targets = task.joint_targets(torch.from_numpy(action))[0].numpy()
    for _ in range(40):
        out = batch.step(action)
    # PyBullet: the targets at once; MuJoCo: ramped there at max_joint_velocity
    np.testing.assert_allclose(out["state"][0, sp], targets, atol=1e-4)
    batch.close()
