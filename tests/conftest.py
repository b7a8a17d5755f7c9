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
