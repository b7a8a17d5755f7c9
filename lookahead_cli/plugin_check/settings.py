"""Settings of ``check sim`` (a field model shared by the library and its config)."""

from __future__ import annotations

from pydantic import Field

from ..config import Options


class SimCheckOptions(Options):
    """Settings of :func:`check_simulator`."""

    num_envs: int = Field(4, ge=1, le=256, description="Environment copies stepped.")
    steps: int | None = Field(None, ge=1, description="Control steps of the main rollout "
                              "(None: the time limit plus 2, so that episodes can time out; "
                              "at most max_steps).")
    max_steps: int = Field(2000, ge=1, description="Upper bound of the default steps.")
    determinism_steps: int = Field(40, ge=1, description="Steps of each of the two "
                                   "same-seed rollouts that are compared.")
    seed: int = Field(0, description="Seed of the environments and of the random actions.")
    atol: float = Field(1e-4, gt=0, description="Absolute tolerance of reward and "
                        "episode-return comparisons (float32 sums).")
    rtol: float = Field(1e-4, ge=0, description="Relative tolerance of the same.")
