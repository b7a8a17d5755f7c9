"""The report's error definitions on models whose errors are known exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lookahead_cli.contracts import DynamicsModel
from lookahead_cli.data import TransitionDataset
from lookahead_cli.data.model_errors import (
    one_step_errors,
    open_loop_errors,
    rotation_angle,
    trajectory,
)
from lookahead_cli.data.synthetic import TINY_LAYOUT, LinearSystem, write_linear_dataset


class Oracle(DynamicsModel):
    """The true system, optionally with a constant offset on object_pos."""

    def __init__(self, system: LinearSystem, offset: float = 0.0) -> None:
        self.system, self.layout, self.action_size = system, system.layout, system.action_size
        self.offset = offset

    def predict(self, state, action):
        out = torch.from_numpy(self.system.step(state.numpy(), action.numpy()))
        out[:, self.layout.slice("object_pos")] += self.offset
        return out

    def save(self, directory):  # pragma: no cover - not needed
        raise NotImplementedError


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    system = LinearSystem.random(TINY_LAYOUT, 2, seed=4)
    path = tmp_path_factory.mktemp("eval") / "d.h5"
    write_linear_dataset(path, system, steps=150, num_envs=4, max_episode_steps=40)
    with TransitionDataset(path) as ds:
        yield system, ds


def test_rotation_angle():
    half = math.pi / 8  # a rotation of pi/4 about z, in (x, y, z, w)
    q1 = np.array([[0.0, 0.0, 0.0, 1.0]])
    q2 = np.array([[0.0, 0.0, math.sin(half), math.cos(half)]])
    assert rotation_angle(q1, q2)[0] == pytest.approx(math.pi / 4)
    assert rotation_angle(q2, -q2)[0] == pytest.approx(0.0, abs=1e-7)  # same rotation
    tiny = np.array([[0.0, 0.0, math.sin(5e-5), math.cos(5e-5)]])
    assert rotation_angle(q1, tiny)[0] == pytest.approx(1e-4, rel=1e-6)


def test_a_perfect_model_has_zero_errors_open_loop_too(data):
    system, ds = data
    split = ds.split(0.1, 0.2, seed=0).test
    one = one_step_errors(Oracle(system), split)
    assert one["rmse"] == pytest.approx(0.0, abs=1e-6)
    assert one["transitions"] == split.num_transitions
    assert set(one["mae"]) == {"joint_pos", "joint_vel", "object_pos", "object_quat",
                               "orientation_rad", "object_linvel"}
    loop = open_loop_errors(Oracle(system), split, horizons=(1, 5, 20))
    for k in ("1", "5", "20"):
        assert loop[k]["transitions"] > 0 and loop[k]["rmse"] < 1e-5
    assert open_loop_errors(Oracle(system), split, horizons=(1000,))["1000"] == {
        "transitions": 0}


def test_a_constant_offset_shows_in_its_component_only(data):
    system, ds = data
    split = ds.split(0.1, 0.2, seed=0).test
    errors = one_step_errors(Oracle(system, offset=0.01), split)
    assert errors["mae"]["object_pos"] == pytest.approx(0.01, rel=1e-4)
    assert errors["mae"]["joint_pos"] == pytest.approx(0.0, abs=1e-7)
    predicted_values = TINY_LAYOUT.size - 2  # all but prev_action
    assert errors["rmse"] == pytest.approx(math.sqrt(3 * 0.01**2 / predicted_values), rel=1e-3)
    # open loop: the offset accumulates through object_pos' own dynamics
    loop = open_loop_errors(Oracle(system, offset=0.01), split, horizons=(1, 2))
    assert loop["1"]["mae"]["object_pos"] == pytest.approx(0.01, rel=1e-4)
    assert loop["2"]["mae"]["object_pos"] > 0.01


def test_trajectory_restarts_open_loop_from_the_truth(data):
    system, ds = data
    episode = int(np.argmax(ds.lengths))
    assert ds.lengths[episode] >= 30
    traj = trajectory(Oracle(system, offset=0.01), ds, episode, max_steps=30, restart_every=10)
    s = TINY_LAYOUT.slice("object_pos")
    err = np.abs(traj["open_loop"][:, s] - traj["true"][:, s]).mean(1)
    assert traj["true"].shape == traj["one_step"].shape == traj["open_loop"].shape
    assert err[0] == pytest.approx(0.01, rel=1e-3) and err[10] == pytest.approx(0.01, rel=1e-3)
    assert err[9] > err[0]


def test_no_change_baseline_errors_are_the_deltas(data):
    from lookahead_cli.data.model_errors import NoChange

    system, ds = data
    split = ds.split(0.1, 0.2, seed=0).test
    arrays = split.arrays()
    errors = one_step_errors(NoChange(ds.layout, ds.action_size), split)
    s = TINY_LAYOUT.slice("joint_vel")
    expected = np.abs(arrays["next_state"][:, s] - arrays["state"][:, s]).mean()
    assert errors["mae"]["joint_vel"] == pytest.approx(float(expected), rel=1e-5)


def test_quaternion_sign_flips_are_not_errors(tmp_path):
    system = LinearSystem.random(TINY_LAYOUT, 2, seed=4)
    path = write_linear_dataset(tmp_path / "flips.h5", system, steps=100, num_envs=4,
                                p_flip=0.3)
    with TransitionDataset(path) as ds:
        data = ds.read(0, ds.num_transitions)
        q = TINY_LAYOUT.slice("object_quat")
        assert ((data["state"][:, q] * data["next_state"][:, q]).sum(1) < 0).mean() > 0.2
        errors = one_step_errors(Oracle(system), ds.split(0.1, 0.1).test)
        assert errors["mae"]["object_quat"] < 1e-6 and errors["rmse"] < 1e-6
