"""Shared fixtures: test-only plugin distributions installed onto sys.path."""

from __future__ import annotations

import importlib
import sys
import textwrap
from pathlib import Path

import pytest
import torch

torch.set_num_threads(1)


def _write_dist(root: Path, name: str, version: str, entry_points: dict, modules: dict) -> None:
    """A minimal installed distribution: modules plus a .dist-info with entry points."""
    info = root / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\nSummary: test plugin\n"
    )
    lines = []
    for group, eps in entry_points.items():
        lines.append(f"[{group}]")
        lines.extend(f"{ep} = {target}" for ep, target in eps.items())
        lines.append("")
    (info / "entry_points.txt").write_text("\n".join(lines))
    for mod, source in modules.items():
        path = root / (mod.replace(".", "/") + ".py")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(source))


#: Every test plugin (the modules of ``tests/fakes``), registered one way: the entry
#: points of one test-only distribution, ``lookahead-test-fakes``.
FAKE_ENTRY_POINTS = {
    "lookahead.simulators": {"point": "tests.fakes.point:PointSimulator",
                             "fakelin": "tests.fakes.linear:FakeLinearSim"},
    "lookahead.policies": {"point-policy": "tests.fakes.point:PointPolicyPlugin",
                           "fakepol": "tests.fakes.linear:FakePolicyPlugin"},
    "lookahead.dynamics": {"point-model": "tests.fakes.point:PointDynamicsPlugin"},
}


@pytest.fixture(scope="session")
def fake_dist(tmp_path_factory) -> Path:
    """The folder holding the ``lookahead-test-fakes`` distribution (entry points only;
    the modules are ``tests.fakes.*``, importable from the repository root)."""
    root = tmp_path_factory.mktemp("fakes-site")
    _write_dist(root, "lookahead-test-fakes", "0.1", FAKE_ENTRY_POINTS, {})
    return root


@pytest.fixture
def fake_plugins(fake_dist, monkeypatch):
    """Make the test plugins visible for one test, as an installed distribution: the
    registry, pool workers (spawned with this ``sys.path``) and Ray workers (their
    ``PYTHONPATH``, see ``tests/sweeps/conftest.py``) find them like any plugin."""
    monkeypatch.syspath_prepend(str(fake_dist))
    importlib.invalidate_caches()
    return fake_dist


@pytest.fixture
def install_dist(tmp_path, monkeypatch):
    """Install a test-only distribution on sys.path for the duration of a test.

    Usage: ``install_dist("my-dist", "1.2", {"lookahead.simulators": {"x": "mod:F"}},
    {"mod": "source"})``.
    """
    added: list[str] = []

    def install(name: str, version: str, entry_points: dict, modules: dict) -> Path:
        root = tmp_path / f"site-{name}"
        _write_dist(root, name, version, entry_points, modules)
        monkeypatch.syspath_prepend(str(root))
        added.extend(modules)
        importlib.invalidate_caches()
        return root

    yield install
    for mod in added:
        sys.modules.pop(mod, None)


FAKE_SIM = '''
from pydantic import Field
from lookahead_cli.config import Options
from lookahead_cli.contracts import SimulatorPlugin


class FakeOptions(Options):
    density: float = Field(1.0, gt=0, description="Density multiplier.")
    object: str = Field("cube", description="Object name.")


class FakeSim(SimulatorPlugin):
    Options = FakeOptions
    summary = "A fake simulator for tests."

    def make_task(self, options):
        raise NotImplementedError

    def make_env(self, options, num_envs, seed):
        raise NotImplementedError
'''
