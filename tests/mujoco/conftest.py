"""Fixtures of the MuJoCo simulator tests: a private asset cache and small builders."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def asset_cache(tmp_path_factory):
    """Object assets (PyBullet's, for comparisons) go into a temporary cache."""
    root = tmp_path_factory.mktemp("lookahead-cache")
    old = os.environ.get("LOOKAHEAD_CACHE")
    os.environ["LOOKAHEAD_CACHE"] = str(root)
    yield root
    if old is None:
        os.environ.pop("LOOKAHEAD_CACHE", None)
    else:
        os.environ["LOOKAHEAD_CACHE"] = old


def make_batch(autoreset: bool = True, env_ids=(0,), **options):
    """An in-process :class:`EnvBatch` of MuJoCo copies with these options."""
    from lookahead_mujoco.options import MuJoCoOptions
    from lookahead_mujoco.physics import MuJoCoBuilder
    from lookahead_rh8d.episodes import EnvBatch

    opts = MuJoCoOptions(**options)
    return EnvBatch(opts, MuJoCoBuilder(opts)(len(env_ids)), list(env_ids), autoreset=autoreset)
