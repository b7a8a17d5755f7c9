"""Episode videos: RGB frames into a GIF, or an MP4 when imageio-ffmpeg is installed.

Commands that run episodes (``plan-eval --video`` and the like) collect frames with
``env.render(...)`` and hand them here. The file is written under a temporary name and
renamed into place, so an interrupted run leaves no half-written video.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import UserError
from .runs import atomic_path

#: Extensions :func:`write_video` understands.
FORMATS = (".gif", ".mp4")


def _check_frames(frames: list[np.ndarray]) -> list[np.ndarray]:
    if len(frames) == 0:
        raise UserError("no frames to write")
    out = []
    shape = None
    for frame in frames:
        arr = np.asarray(frame)
        if arr.ndim != 3 or arr.shape[2] not in (3, 4):
            raise UserError(f"frames must be [height, width, 3] RGB arrays, got {arr.shape}")
        if shape is None:
            shape = arr.shape
        elif arr.shape != shape:
            raise UserError(f"frames differ in size: {shape} and {arr.shape}")
        if arr.dtype != np.uint8:
            arr = np.clip(arr, 0, 255).astype(np.uint8)
        out.append(np.ascontiguousarray(arr[:, :, :3]))
    return out


def write_video(frames: list[np.ndarray], path: Path | str, fps: float = 30.0) -> Path:
    """Write ``frames`` as a GIF or MP4 (by ``path``'s extension), atomically.

    Args:
        frames: RGB (or RGBA) ``uint8`` arrays ``[height, width, 3]``, all one size.
        path: the file to write; ``.gif`` or ``.mp4``.
        fps: frames per second.

    Returns:
        ``path``.

    Raises:
        UserError: an unknown extension, bad frames, or an MP4 without imageio-ffmpeg.
    """
    import imageio.v2 as imageio

    path = Path(path)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise UserError(f"video {path}: unknown format {ext or '(none)'}; use .gif or .mp4")
    if fps <= 0:
        raise UserError(f"video fps must be positive, got {fps}")
    data = _check_frames(frames)
    if ext == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise UserError(
                f"video {path}: MP4 needs the imageio-ffmpeg package (pip install "
                "imageio-ffmpeg); use a .gif path instead"
            ) from None
        with atomic_path(path) as tmp:
            writer = imageio.get_writer(tmp, format="FFMPEG", mode="I", fps=fps,
                                        codec="libx264", macro_block_size=1)
            try:
                for frame in data:
                    writer.append_data(frame)
            finally:
                writer.close()
        return path
    with atomic_path(path) as tmp:
        # GIF frame durations are in milliseconds (Pillow plugin); loop forever.
        imageio.mimwrite(tmp, data, format="GIF", duration=1000.0 / fps, loop=0)
    return path
