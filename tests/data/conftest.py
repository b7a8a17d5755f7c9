"""Fixtures of the dataset tests: the fake linear simulator and policy as plugins."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

FAKE_SOURCE = (Path(__file__).parent / "fake_linear_sim.py").read_text()


@pytest.fixture
def fake_plugins(install_dist):
    """Install ``fakelin`` (simulator) and ``fakepol`` (policy) through entry points."""
    install_dist(
        "lookahead-fake-linear", "0.0.1",
        {"lookahead.simulators": {"fakelin": "lookahead_fake_linear:FakeLinearSim"},
         "lookahead.policies": {"fakepol": "lookahead_fake_linear:FakePolicyPlugin"}},
        {"lookahead_fake_linear": FAKE_SOURCE},
    )


@pytest.fixture
def fake_policy_run(fake_plugins, tmp_path):
    """A train-policy run directory holding a FakePolicy for the fakelin simulator."""
    import lookahead_fake_linear as fake

    run = tmp_path / "policy-run"
    task = fake.FakeLinearTask()
    fake.FakePolicy(task.obs_size, task.action_size, seed=1).save(run / "policy")
    (run / "config.yaml").write_text(yaml.safe_dump({
        "seed": 0, "device": "cpu",
        "sim": {"name": "fakelin", "options": {"object": "egg", "max_episode_steps": 25}},
        "policy": {"name": "fakepol", "options": {}},
    }))
    return run
