"""Fixtures of the MuJoCo simulator tests: a private asset cache and small builders."""

from __future__ import annotations

from tests.fakes.hands import asset_cache, make_hand_batch

__all__ = ["asset_cache", "make_batch"]


def make_batch(autoreset: bool = True, env_ids=(0,), **options):
    """An in-process MuJoCo :class:`EnvBatch` with these options."""
    return make_hand_batch("mujoco", autoreset, env_ids, **options)
