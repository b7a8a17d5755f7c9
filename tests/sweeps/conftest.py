"""Fixtures of the sweep tests: the fake point plugins as an installed distribution, and
one local Ray instance at tiny scale for the whole session."""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

ENTRY_POINTS = """\
[lookahead.simulators]
sweep-point = tests.sweeps.sweep_fakes:SweepPointSim

[lookahead.policies]
sweep-policy = tests.sweeps.sweep_fakes:SweepPolicyPlugin

[lookahead.dynamics]
sweep-model = tests.sweeps.sweep_fakes:SweepModelPlugin
"""


@pytest.fixture(scope="session")
def fake_dist(tmp_path_factory) -> Path:
    """A ``lookahead-sweep-tests`` distribution registering the point plugins.

    It goes on ``sys.path`` for the session: pool workers (spawned with the driver's
    ``sys.path``) and Ray workers (``PYTHONPATH``) discover it like any plugin.
    """
    root = tmp_path_factory.mktemp("sweep-site")
    info = root / "lookahead_sweep_tests-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: lookahead-sweep-tests\n"
                                   "Version: 0.1\nSummary: sweep test plugins\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    sys.path.insert(0, str(root))
    importlib.invalidate_caches()
    yield root
    sys.path.remove(str(root))


@pytest.fixture(scope="session")
def ray_local(fake_dist):
    """A local Ray instance with one CPU and no dashboard (skipped without Ray)."""
    if importlib.util.find_spec("ray") is None:
        pytest.skip("ray is not installed (pip install lookahead[ray])")
    import ray

    if not ray.is_initialized():
        path = os.pathsep.join([str(REPO), str(fake_dist)])
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"PYTHONPATH": path, "OMP_NUM_THREADS": "1"}})
    yield ray
    ray.shutdown()


@pytest.fixture(autouse=True)
def _fresh_plugin_cache():
    """Each test looks plugins up afresh (the sweep commands cache factories)."""
    from lookahead_cli.sweeps import evaluate
    from lookahead_cli.sweeps.sources import plugin_factory

    caches = (plugin_factory, evaluate._policy_run, evaluate._dynamics_run)
    for cache in caches:
        cache.cache_clear()
    yield
    for cache in caches:
        cache.cache_clear()
