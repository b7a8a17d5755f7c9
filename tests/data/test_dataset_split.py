"""Splits are by episode (seeded), never by transition."""

from __future__ import annotations

import numpy as np
import pytest

from lookahead_cli.data import TransitionDataset
from lookahead_cli.data.synthetic import TINY_LAYOUT, LinearSystem, write_linear_dataset
from lookahead_cli.errors import UserError


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    path = tmp_path_factory.mktemp("split") / "d.h5"
    write_linear_dataset(path, LinearSystem.random(TINY_LAYOUT, 2, seed=2), steps=400,
                         num_envs=5, max_episode_steps=40, p_terminate=0.03)
    with TransitionDataset(path) as ds:
        yield ds


def test_split_is_by_whole_episodes(dataset):
    splits = dataset.split(val=0.15, test=0.2, seed=7)
    sets = [set(s.episodes.tolist()) for s in (splits.train, splits.val, splits.test)]
    assert all(sets)
    assert not (sets[0] & sets[1]) and not (sets[0] & sets[2]) and not (sets[1] & sets[2])
    assert set.union(*sets) == set(range(dataset.num_episodes))
    n = dataset.num_transitions
    assert splits.train.num_transitions + splits.val.num_transitions + \
        splits.test.num_transitions == n
    # each fraction is met to within one episode's length
    longest = int(dataset.lengths.max())
    assert 0.2 * n <= splits.test.num_transitions < 0.2 * n + longest
    assert 0.15 * n <= splits.val.num_transitions < 0.15 * n + longest
    # rows of a split are exactly the rows of its episodes
    test_rows = splits.test.arrays(["state"])["state"]
    expected = np.concatenate([dataset.episode(e, ["state"])["state"]
                               for e in splits.test.episodes])
    np.testing.assert_array_equal(test_rows, expected)


def test_split_is_seeded(dataset):
    a = dataset.split(0.1, 0.1, seed=1)
    b = dataset.split(0.1, 0.1, seed=1)
    c = dataset.split(0.1, 0.1, seed=2)
    assert a.test.episodes.tolist() == b.test.episodes.tolist()
    assert a.test.episodes.tolist() != c.test.episodes.tolist()


def test_split_refuses_bad_fractions_and_too_few_episodes(dataset, tmp_path):
    with pytest.raises(UserError, match="val \\+ test < 1"):
        dataset.split(val=0.5, test=0.5)
    path = write_linear_dataset(tmp_path / "tiny.h5", LinearSystem.random(TINY_LAYOUT, 2),
                                steps=5, num_envs=2, max_episode_steps=100, p_terminate=0.0)
    with TransitionDataset(path) as ds:
        assert ds.num_episodes == 2
        with pytest.raises(UserError, match="needs at least 3"):
            ds.split(0.1, 0.1)
        two = ds.split(val=0.3, test=0.0)
        assert len(two.train.episodes) == 1 and len(two.val.episodes) == 1
