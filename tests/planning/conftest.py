"""Fixtures: the fake point plugins registered under test-only names."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from planning_fakes import (  # noqa: E402
    GaussianPolicy,
    PointDynamics,
    PointDynamicsPlugin,
    PointPolicyPlugin,
    PointSimulator,
)

from lookahead_cli import registry  # noqa: E402

FAKES = {
    ("simulator", "point"): PointSimulator,
    ("policy", "point-policy"): PointPolicyPlugin,
    ("dynamics", "point-model"): PointDynamicsPlugin,
}


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def fake_plugins(monkeypatch):
    """Make ``registry.find``/``registry.load`` see the point plugins too."""
    real_find, real_load = registry.find, registry.load

    def find(kind, name):
        if (kind, name) in FAKES:
            target = f"planning_fakes:{FAKES[(kind, name)].__name__}"
            return registry.PluginEntry(kind, name, target, "lookahead-tests", "0", None)
        return real_find(kind, name)

    def load(kind, name):
        if (kind, name) in FAKES:
            return FAKES[(kind, name)]()
        return real_load(kind, name)

    monkeypatch.setattr(registry, "find", find)
    monkeypatch.setattr(registry, "load", load)
    return FAKES


def write_policy_run(path: Path, gain: float = 0.3, std: float = 0.5,
                     sim_options: dict | None = None) -> Path:
    """A train-policy run directory holding a point policy."""
    path.mkdir(parents=True, exist_ok=True)
    GaussianPolicy(2, gain=gain, std=std, value_weight=1.0).save(path / "policy")
    cfg = {"seed": 0, "sim": {"name": "point", "options": sim_options or {}},
           "policy": {"name": "point-policy", "options": {}}}
    (path / "config.yaml").write_text(yaml.safe_dump(cfg))
    return path


def write_dynamics_run(path: Path) -> Path:
    """A fit-dynamics run directory holding the exact point model."""
    path.mkdir(parents=True, exist_ok=True)
    PointDynamics(2).save(path / "model")
    (path / "config.yaml").write_text(yaml.safe_dump(
        {"seed": 0, "dynamics": {"name": "point-model", "options": {}}}))
    return path
