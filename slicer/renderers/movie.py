"""Frames to a movie: MP4 (imageio's ffmpeg plugin; ``imageio-ffmpeg`` brings
ffmpeg itself), GIF (imageio's Pillow plugin) or a folder of numbered PNGs.
Used by ``slicer animate`` (``docs/timeseries.md``).

Movies are written under a temporary name beside the target and renamed when
complete, so an interrupted run leaves the old file (or none), never half a
movie; PNG frames are each written atomically.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import RenderError
from ..files import atomic_write, check_output_path
from ..images import save_png

#: What ``--out`` may name: an ``.mp4`` or ``.gif`` file, or a folder for PNGs.
MOVIE_KINDS = ("mp4", "gif", "png")

#: Name of the ``i``-th frame in a PNG folder.
FRAME_NAME = "frame_{:05d}.png"


def movie_kind(out) -> str:
    """``"mp4"``, ``"gif"`` or ``"png"`` (a folder: a path ending in ``/``, an
    existing folder or a name without a suffix).

    Raises
    ------
    RenderError
        Another suffix.
    """
    s = os.fspath(out)
    low = s.lower()
    if low.endswith(".mp4"):
        return "mp4"
    if low.endswith(".gif"):
        return "gif"
    if s.endswith(("/", os.sep)) or os.path.isdir(s) or not os.path.splitext(s)[1]:
        return "png"
    raise RenderError(f"--out {s}: a movie must be .mp4 or .gif, or a folder for numbered PNGs "
                      f"(end it with /)")


def check_movie_path(out, option="--out"):
    """Fail before the work when ``out`` cannot be written (see :func:`check_output_path`)."""
    kind = movie_kind(out)
    if kind == "png":
        s = os.fspath(out)
        if os.path.exists(s) and not os.path.isdir(s):
            raise NotADirectoryError(f"{option} {s}: exists and is not a folder")
        check_output_path(os.path.join(s, FRAME_NAME.format(0)), option)
    else:
        check_output_path(out, option, suffix="." + kind)
    return kind


class MovieWriter:
    """Append frames (``(h, w, 3)`` uint8 or values in [0, 1]) to a movie.

    Parameters
    ----------
    out : str or path
        ``.mp4``, ``.gif`` or a folder.
    fps : float
        Frames per second.

    Use as a context manager; the movie is complete when it exits without an error.
    """

    def __init__(self, out, fps=10.0):
        if not np.isfinite(fps) or fps <= 0:
            raise RenderError(f"--fps must be positive, got {fps}")
        self.out, self.fps = os.fspath(out), float(fps)
        self.kind = movie_kind(out)
        self.n = 0
        self._atomic = self._tmp = self._writer = None

    def __enter__(self):
        if self.kind == "png":
            os.makedirs(self.out, exist_ok=True)
            return self
        from ..extras import require
        if self.kind == "mp4":  # the packages first: no temporary file without them
            iio = require("imageio.v2", "animation", "writing an MP4")
            require("imageio_ffmpeg", "animation", "writing an MP4")
        else:
            iio = require("imageio.v3", "animation", "writing a GIF")
        self._atomic = atomic_write(self.out, "." + self.kind)
        self._tmp = self._atomic.__enter__()
        if self.kind == "mp4":
            try:
                self._writer = iio.get_writer(
                    self._tmp, format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
                    pixelformat="yuv420p", macro_block_size=1, ffmpeg_log_level="error")
            except Exception as exc:  # no ffmpeg: imageio raises RuntimeError/ImportError
                self._atomic.__exit__(type(exc), exc, None)
                raise RenderError(f"cannot write MP4 ({exc}); pip install imageio-ffmpeg") \
                    from None
        else:
            self._writer = iio.imopen(self._tmp, "w", plugin="pillow", extension=".gif")
        return self

    def add(self, image):
        """Append one frame."""
        a = np.asarray(image)
        if a.dtype != np.uint8:
            a = np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)
        a = np.ascontiguousarray(a[..., :3])
        if self.kind == "png":
            save_png(os.path.join(self.out, FRAME_NAME.format(self.n)), a)
        elif self.kind == "mp4":
            # yuv420p needs even sides: repeat the last row / column
            pad = ((0, a.shape[0] % 2), (0, a.shape[1] % 2), (0, 0))
            self._writer.append_data(np.pad(a, pad, mode="edge") if any(p[1] for p in pad)
                                     else a)
        else:
            self._writer.write(a, duration=1000.0 / self.fps, loop=0)
        self.n += 1

    def __exit__(self, exc_type, exc, tb):
        failed = None
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception as err:  # ffmpeg or Pillow failed: no movie
                failed = RenderError(f"cannot finish {self.out}: {err}")
        if self._atomic is not None:  # renames on success, removes the temporary file else
            if exc_type is None and failed is not None:
                self._atomic.__exit__(RenderError, failed, None)
            else:
                self._atomic.__exit__(exc_type, exc, tb)
        if exc_type is None and failed is not None:
            raise failed
        return False
