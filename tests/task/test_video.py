"""Episode videos: GIF frames and timing, atomic writes, one-line errors."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from PIL import Image

from lookahead_cli.errors import UserError
from lookahead_cli.video import write_video


def frames(n: int = 6) -> list[np.ndarray]:
    return [np.full((12, 16, 3), 40 * i, dtype=np.uint8) for i in range(n)]


def test_gif_has_every_frame_at_the_requested_rate(tmp_path) -> None:
    path = write_video(frames(), tmp_path / "out" / "episode.gif", fps=20)
    with Image.open(path) as im:
        assert im.n_frames == 6 and im.size == (16, 12)
        assert im.info["duration"] == 50
        im.seek(3)
        assert np.asarray(im.convert("RGB"))[0, 0, 0] == 120
    assert [p.name for p in path.parent.iterdir()] == ["episode.gif"]  # no temp file left


def test_rgba_and_float_frames_are_accepted(tmp_path) -> None:
    rgba = [np.zeros((8, 8, 4), dtype=np.uint8), np.ones((8, 8, 4), dtype=np.float32) * 255]
    write_video(rgba, tmp_path / "a.gif", fps=10)
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 2


def test_bad_inputs_are_user_errors(tmp_path) -> None:
    with pytest.raises(UserError, match="no frames"):
        write_video([], tmp_path / "a.gif")
    with pytest.raises(UserError, match="format"):
        write_video(frames(), tmp_path / "a.avi")
    with pytest.raises(UserError, match="differ"):
        write_video([np.zeros((4, 4, 3), np.uint8), np.zeros((5, 4, 3), np.uint8)],
                    tmp_path / "a.gif")
    with pytest.raises(UserError, match="fps"):
        write_video(frames(), tmp_path / "a.gif", fps=0)
    assert not (tmp_path / "a.gif").exists()


def test_mp4_needs_imageio_ffmpeg(tmp_path) -> None:
    if importlib.util.find_spec("imageio_ffmpeg") is not None:
        path = write_video(frames(), tmp_path / "a.mp4", fps=10)
        assert path.stat().st_size > 0
        return
    with pytest.raises(UserError, match="imageio-ffmpeg") as info:
        write_video(frames(), tmp_path / "a.mp4", fps=10)
    assert "\n" not in str(info.value)
    assert not (tmp_path / "a.mp4").exists()
