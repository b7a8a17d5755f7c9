"""``render(index, width, height)`` of the MuJoCo vector env: an RGB frame of the scene.

MuJoCo picks its OpenGL platform when it is first imported (``MUJOCO_GL``), so each
platform is tried in a fresh Python process: the one ``MUJOCO_GL`` names, then EGL and
OSMesa (the headless ones). The frames come back as a ``.npz`` file. Where none of them
can make a context the tests are skipped, with each platform's reason.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

WIDTH, HEIGHT = 64, 48

#: Renders copies 0 and 1 of a freshly reset env into the .npz file named by argv[1].
_SCRIPT = f"""
import sys
import numpy as np
from lookahead_mujoco.plugin import MuJoCoSimulator

env = MuJoCoSimulator().make_env({{"num_workers": 1}}, 2, seed=0)
env.reset(seed=3)
frames = [env.render(i, {WIDTH}, {HEIGHT}) for i in range(2)]
env.close()
np.savez(sys.argv[1], first=frames[0], second=frames[1])
"""


def _platforms() -> list[str]:
    """OpenGL platforms to try, the environment's own first."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    return list(dict.fromkeys([p for p in (chosen, "egl", "osmesa") if p]))


def _render_with(platform: str, out: Path) -> str | None:
    """Render in a fresh process on ``platform``; ``None`` on success, else the reason."""
    env = {**os.environ, "MUJOCO_GL": platform}
    env.pop("PYOPENGL_PLATFORM", None)  # let MuJoCo set the one its platform needs
    try:
        done = subprocess.run([sys.executable, "-c", _SCRIPT, str(out)], env=env,
                              capture_output=True, text=True, timeout=180)
    except subprocess.TimeoutExpired:
        return "timed out"
    if done.returncode == 0 and out.is_file():
        return None
    lines = (done.stderr or done.stdout).strip().splitlines()
    return lines[-1] if lines else f"exit code {done.returncode}"


@pytest.fixture(scope="module")
def frames(tmp_path_factory) -> dict[str, np.ndarray]:
    """The two frames, from the first platform that can render."""
    reasons = []
    for platform in _platforms():
        out = tmp_path_factory.mktemp(f"render-{platform}") / "frames.npz"
        reason = _render_with(platform, out)
        if reason is None:
            with np.load(out) as data:
                return {name: data[name] for name in data.files}
        reasons.append(f"MUJOCO_GL={platform}: {reason}")
    pytest.skip("no OpenGL context could be made for MuJoCo's renderer ("
                + "; ".join(reasons) + ")")


def test_render_returns_an_rgb_uint8_frame_of_the_asked_size(frames) -> None:
    for frame in frames.values():
        assert frame.dtype == np.uint8
        assert frame.shape == (HEIGHT, WIDTH, 3)


def test_render_shows_a_scene_not_a_blank_frame(frames) -> None:
    for frame in frames.values():
        pixels = frame.reshape(-1, 3)
        colours = np.unique(pixels, axis=0)
        assert len(colours) >= 20, len(colours)
        assert pixels.astype(np.float64).std(axis=0).max() > 10.0
        # neither all black nor all one colour: the hand and the object cover part of it
        background = np.all(pixels == np.median(pixels, axis=0), axis=1)
        assert background.mean() < 0.95, background.mean()


def test_render_shows_the_copy_asked_for(frames) -> None:
    # the two copies hold the cube at different spawn orientations and goals
    gap = np.abs(frames["first"].astype(np.int16) - frames["second"].astype(np.int16))
    assert (gap.max(axis=2) > 30).mean() > 0.001, gap.max()
