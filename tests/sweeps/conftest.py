"""Fixtures of the sweep tests: one local Ray instance at tiny scale for the whole session
(the point plugins come from ``tests/conftest.py``)."""

from __future__ import annotations

import importlib
import importlib.util
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def ray_local(fake_dist):
    """A local Ray instance with one CPU and no dashboard (skipped without Ray); its
    workers find the test plugins through ``PYTHONPATH``."""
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
