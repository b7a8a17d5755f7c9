"""Fixtures of the dataset tests (the ``fakelin`` and ``fakepol`` plugins come from
``tests/conftest.py``)."""

from __future__ import annotations

import pytest
import yaml

from tests.fakes import linear as fake


@pytest.fixture
def fake_policy_run(fake_plugins, tmp_path):
    """A train-policy run directory holding a FakePolicy for the fakelin simulator."""
    run = tmp_path / "policy-run"
    task = fake.FakeLinearTask()
    fake.FakePolicy(task.obs_size, task.action_size, seed=1).save(run / "policy")
    (run / "config.yaml").write_text(yaml.safe_dump({
        "seed": 0, "device": "cpu",
        "sim": {"name": "fakelin", "options": {"object": "egg", "max_episode_steps": 25}},
        "policy": {"name": "fakepol", "options": {}},
    }))
    return run
