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


def real_transitions(sim, options, steps: int = 30, seed: int = 0):
    """``(state, action, next_state)`` of random-action steps of 2 copies of ``sim``."""
    import numpy as np

    env = sim.make_env(options, 2, seed=seed)
    rng = np.random.default_rng(seed)
    state, _ = env.reset(seed)
    rows = []
    for _ in range(steps):
        action = rng.uniform(-1, 1, (2, env.task.action_size)).astype(np.float32)
        res = env.step(action)
        rows.append((state.copy(), action, res.info["final_state"].copy()))
        state = res.state
    env.close()
    return [np.concatenate(x) for x in zip(*rows)]
