"""Writer -> reader round trip: values, episode boundaries, attributes, streaming."""

from __future__ import annotations

import numpy as np
import pytest

from lookahead_cli.contracts import StateLayout
from lookahead_cli.data import TransitionDataset, TransitionWriter
from lookahead_cli.data.schema import END_OPEN, END_TERMINATED, END_TRUNCATED
from lookahead_cli.data.synthetic import TINY_LAYOUT, LinearSystem, write_linear_dataset
from lookahead_cli.errors import UserError

LAYOUT = StateLayout((("joint_pos", 2), ("prev_action", 1)))


def _steps(n_envs: int, n_steps: int, seed: int = 0):
    """Random steps with hand-placed episode ends."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(n_steps):
        term = np.zeros(n_envs, bool)
        trunc = np.zeros(n_envs, bool)
        if t == 2:
            term[0] = True  # env 0: episode of 3 steps, terminated
        if t == 4 and n_envs > 1:
            trunc[1] = True  # env 1: episode of 5 steps, truncated
        out.append((rng.normal(size=(n_envs, 3)).astype(np.float32),
                    rng.uniform(-1, 1, size=(n_envs, 1)).astype(np.float32),
                    rng.normal(size=(n_envs, 3)).astype(np.float32),
                    rng.normal(size=(n_envs, 2)).astype(np.float32),
                    rng.normal(size=n_envs).astype(np.float32), term, trunc))
    return out


def test_round_trip_values_episodes_and_attrs(tmp_path):
    path = tmp_path / "d.h5"
    steps = _steps(n_envs=2, n_steps=7)
    with TransitionWriter(path, layout=LAYOUT, action_size=1, goal_size=2, num_envs=2,
                          attrs={"simulator": "x", "seed": 5, "policy_sha256": "ab" * 32,
                                 "sim_options": {"object": "egg", "density": 2.0}}) as w:
        for step in steps:
            w.add(*step)
    ds = TransitionDataset(path)
    assert ds.complete and ds.num_transitions == 14
    assert ds.layout == LAYOUT and ds.action_size == 1 and ds.goal_size == 2
    assert ds.attrs["seed"] == 5 and ds.attrs["simulator"] == "x"
    assert ds.attrs["sim_options"] == {"object": "egg", "density": 2.0}
    assert ds.attrs["object"] == "egg" and ds.attrs["density"] == 2.0  # copied to the top
    assert ds.attrs["layout"] == LAYOUT.to_dict()
    # env 0: [0..2] terminated, [3..6] open; env 1: [0..4] truncated, [5..6] open
    episodes = sorted(zip(ds.envs.tolist(), ds.lengths.tolist(), ds.ends.tolist()))
    assert episodes == [(0, 3, END_TERMINATED), (0, 4, END_OPEN), (1, 2, END_OPEN),
                        (1, 5, END_TRUNCATED)]
    for e in range(ds.num_episodes):
        env, data = int(ds.envs[e]), ds.episode(e)
        first = 0 if ds.ends[e] != END_OPEN else 7 - int(ds.lengths[e])
        for t in range(int(ds.lengths[e])):
            state, action, nxt, goal, reward, term, trunc = steps[first + t]
            np.testing.assert_array_equal(data["state"][t], state[env])
            np.testing.assert_array_equal(data["action"][t], action[env])
            np.testing.assert_array_equal(data["next_state"][t], nxt[env])
            np.testing.assert_array_equal(data["goal"][t], goal[env])
            assert data["reward"][t] == reward[env]
            assert data["terminated"][t] == term[env] and data["truncated"][t] == trunc[env]
    ds.close()


def test_streamed_batches_hold_every_transition_once(tmp_path):
    system = LinearSystem.random(TINY_LAYOUT, 2, seed=0)
    path = write_linear_dataset(tmp_path / "lin.h5", system, steps=120, num_envs=3)
    ds = TransitionDataset(path)
    split = ds.split(val=0.0, test=0.0).train
    whole = split.arrays()["state"]
    streamed = np.concatenate([b["state"] for b in split.iter_batches(
        32, shuffle=True, seed=3, block_rows=50)])
    assert streamed.shape == whole.shape == (360, TINY_LAYOUT.size)
    np.testing.assert_array_equal(np.sort(streamed.view("V64"), axis=0),
                                  np.sort(whole.view("V64"), axis=0))
    assert not np.array_equal(streamed, whole)  # shuffled
    # the dataset continues itself inside an episode
    e = ds.episode(0)
    np.testing.assert_array_equal(e["state"][1:], e["next_state"][:-1])
    ds.close()


def test_long_episodes_are_cut_into_open_segments(tmp_path):
    path = tmp_path / "long.h5"
    with TransitionWriter(path, layout=LAYOUT, action_size=1, goal_size=0, num_envs=1,
                          max_episode_rows=4) as w:
        for state, action, nxt, _g, r, _t, _u in _steps(1, 10):
            no = np.zeros(1, bool)
            w.add(state, action, nxt, None, r, no, no)
    with TransitionDataset(path) as ds:
        assert ds.lengths.tolist() == [4, 4, 2] and set(ds.ends.tolist()) == {END_OPEN}
        assert ds.read(0, 3, ["goal"])["goal"].shape == (3, 0)


def test_existing_file_is_not_overwritten(tmp_path):
    path = tmp_path / "d.h5"
    path.write_bytes(b"keep me")
    with pytest.raises(UserError, match="exists; pass --force"):
        TransitionWriter(path, layout=LAYOUT, action_size=1, goal_size=0, num_envs=1)
    assert path.read_bytes() == b"keep me"
