"""Truncated, corrupt or foreign files give one line naming the file; merge checks."""

from __future__ import annotations

import h5py
import pytest
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.contracts import StateLayout
from lookahead_cli.data import TransitionDataset, merge_datasets
from lookahead_cli.data.synthetic import (
    TINY_LAYOUT,
    TINY_LINEAR_LAYOUT,
    LinearSystem,
    write_linear_dataset,
)
from lookahead_cli.errors import UserError


@pytest.fixture
def good(tmp_path):
    return write_linear_dataset(tmp_path / "good.h5", LinearSystem.random(TINY_LAYOUT, 2),
                                steps=200, num_envs=4)


def test_truncated_file(good, tmp_path):
    bad = tmp_path / "truncated.h5"
    bad.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(UserError) as info:
        TransitionDataset(bad)
    message = str(info.value)
    assert str(bad) in message and "\n" not in message


def test_garbage_and_foreign_files(tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x00not hdf5 at all" * 100)
    with pytest.raises(UserError, match="junk.h5: not a readable HDF5 file"):
        TransitionDataset(junk)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = [1, 2, 3]
    with pytest.raises(UserError, match="foreign.h5: not a lookahead transition dataset"):
        TransitionDataset(foreign)
    with pytest.raises(UserError, match="dataset not found"):
        TransitionDataset(tmp_path / "missing.h5")


def test_damaged_episode_index(good):
    with h5py.File(good, "r+") as f:
        f["episodes/length"][0] += 1
    with pytest.raises(UserError, match="episode index does not match"):
        TransitionDataset(good)


def test_cli_reports_a_corrupt_dataset_in_one_line(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"garbage" * 50)
    result = CliRunner().invoke(app, ["fit-dynamics", "--dataset", str(bad),
                                      "--run-dir", str(tmp_path / "run")])
    assert result.exit_code == 2
    lines = [line for line in result.output.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and "bad.h5" in lines[0] and "error" in lines[0]
    assert not (tmp_path / "run").exists()


def test_merge_refuses_different_layouts(good, tmp_path):
    other = write_linear_dataset(tmp_path / "other.h5",
                                 LinearSystem.random(TINY_LINEAR_LAYOUT, 3), steps=20)
    with pytest.raises(UserError) as info:
        merge_datasets([good, other], tmp_path / "m.h5")
    message = str(info.value)
    assert TINY_LAYOUT.describe() in message and TINY_LINEAR_LAYOUT.describe() in message
    assert not (tmp_path / "m.h5").exists()


def test_merge_keeps_episodes_and_records_shards(good, tmp_path):
    second = write_linear_dataset(tmp_path / "second.h5", LinearSystem.random(TINY_LAYOUT, 2),
                                  steps=50, num_envs=2, seed=9)
    out = merge_datasets([good, second], tmp_path / "merged.h5")
    with TransitionDataset(good) as a, TransitionDataset(second) as b, \
            TransitionDataset(out) as m:
        assert m.num_transitions == a.num_transitions + b.num_transitions
        assert m.num_episodes == a.num_episodes + b.num_episodes
        assert [s["file"] for s in m.attrs["merged_from"]] == ["good.h5", "second.h5"]
        assert m.attrs["seeds"] == [0, 9] and m.attrs["num_envs"] == 6
        shard = m.file["episodes/shard"][:]
        assert (shard[: a.num_episodes] == 0).all() and (shard[a.num_episodes:] == 1).all()
        last = m.episode(m.num_episodes - 1)
        ref = b.episode(b.num_episodes - 1)
        for key in ("state", "action", "next_state", "reward"):
            assert (last[key] == ref[key]).all()
        assert m.layout == StateLayout.from_dict(a.attrs["layout"])
    with pytest.raises(UserError, match="exists; pass --force"):
        merge_datasets([good], out)
    # into a directory that does not exist yet (it was a traceback)
    deep = merge_datasets([good, second], tmp_path / "new" / "dir" / "merged.h5")
    with TransitionDataset(deep) as m:
        assert m.num_transitions == a.num_transitions + b.num_transitions


def test_merge_names_only_the_options_that_differ(good, tmp_path):
    system = LinearSystem.random(TINY_LAYOUT, 2)
    opts = {"system": "linear", "gain": 0.3, "task": {"goal_mode": "any", "fall": 0.2}}
    a = write_linear_dataset(tmp_path / "a.h5", system, steps=20,
                             attrs={"sim_options": opts})
    b = write_linear_dataset(tmp_path / "b.h5", system, steps=20, seed=1, attrs={
        "sim_options": {**opts, "task": {"goal_mode": "vertical", "fall": 0.2}}})
    with pytest.raises(UserError) as info:
        merge_datasets([a, b], tmp_path / "m.h5")
    message = str(info.value)
    assert message.endswith("differ in sim_options: task.goal_mode 'vertical' vs 'any'")
    assert "gain" not in message and "\n" not in message
