"""In-process batches of either hand backend, for the tests both must pass."""

from __future__ import annotations

import pytest

BACKENDS = ("pybullet", "mujoco")


@pytest.fixture(scope="session", autouse=True)
def asset_cache(tmp_path_factory):
    """Object assets go into a temporary cache for the whole session (a conftest that
    imports this fixture turns it on for its directory)."""
    with pytest.MonkeyPatch.context() as mp:
        root = tmp_path_factory.mktemp("lookahead-cache")
        mp.setenv("LOOKAHEAD_CACHE", str(root))
        yield root


def make_hand_batch(backend: str, autoreset: bool = True, env_ids=(0,), **options):
    """An in-process :class:`~lookahead_rh8d.episodes.EnvBatch` of ``backend``'s copies."""
    from lookahead_rh8d.episodes import EnvBatch

    if backend == "pybullet":
        from lookahead_pybullet.options import PyBulletOptions
        from lookahead_pybullet.plugin import _builder

        opts = PyBulletOptions(**options)
        builder = _builder(opts)
    elif backend == "mujoco":
        from lookahead_mujoco.options import MuJoCoOptions
        from lookahead_mujoco.physics import MuJoCoBuilder

        opts = MuJoCoOptions(**options)
        builder = MuJoCoBuilder(opts)
    else:
        raise ValueError(f"unknown backend {backend!r}")
    return EnvBatch(opts, builder(len(env_ids)), list(env_ids), autoreset=autoreset)
