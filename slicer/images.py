"""Images: size checks, compositing over a background, 8-bit PNG I/O."""

from __future__ import annotations

import io

import numpy as np

from .constants import DEFAULT_BACKGROUND, MAX_IMAGE_SIDE
from .errors import RenderError
from .files import atomic_write


def check_size(size, error=RenderError, what="image size") -> tuple[int, int]:
    """``(width, height)`` as positive integers of at most :data:`MAX_IMAGE_SIDE`,
    or ``error`` naming ``what``."""
    try:
        w, h = size
        if isinstance(w, bool) or isinstance(h, bool) or int(w) != w or int(h) != h:
            raise ValueError
        w, h = int(w), int(h)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{what} must be (width, height) integers, got {size!r}") from None
    if w < 1 or h < 1 or w > MAX_IMAGE_SIDE or h > MAX_IMAGE_SIDE:
        raise error(f"{what} must be between 1 and {MAX_IMAGE_SIDE} pixels a side, "
                    f"got {w}x{h}")
    return w, h


def over_background(rgba, background=DEFAULT_BACKGROUND) -> np.ndarray:
    """(h, w, 3): premultiplied ``rgba`` composited over an opaque background."""
    bg = np.asarray(background, dtype=rgba.dtype).reshape(3)
    return rgba[..., :3] + (1 - rgba[..., 3:4]) * bg


def to_uint8(image) -> np.ndarray:
    """(h, w, c) uint8: values in [0, 1] (sRGB-encoded) rounded to 8 bits."""
    return np.round(np.clip(np.asarray(image, np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)


def _checked_uint8(image):
    a = np.asarray(image)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise RenderError(f"an image to save must have shape (h, w, 3|4), got {a.shape}")
    if a.dtype != np.uint8:
        if not np.isfinite(a).all():
            raise RenderError(f"the image has {int(np.count_nonzero(~np.isfinite(a)))} NaN "
                              "or infinite values; refusing to write them as black")
        a = to_uint8(a)
    return np.ascontiguousarray(a)


def save_png(path, image) -> str:
    """Write ``(h, w, 3|4)`` values in [0, 1] (or uint8) as a PNG, atomically."""
    from PIL import Image
    a = _checked_uint8(image)
    with atomic_write(path, ".png") as tmp:
        Image.fromarray(a).save(tmp, format="PNG")
    return str(path)


def png_bytes(image) -> bytes:
    """The PNG file of ``image`` (as :func:`save_png` writes it), in memory."""
    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(_checked_uint8(image)).save(buf, format="PNG")
    return buf.getvalue()


def load_png(path) -> np.ndarray:
    """(h, w, 3) float64 in [0, 1] from an 8-bit PNG (alpha dropped)."""
    from PIL import Image
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), np.float64) / 255.0


def difference_image(a, b, gain=4.0) -> np.ndarray:
    """(h, w, 3) float64: a simple heat map of the per-pixel colour difference
    ``|a - b|`` (Euclidean in sRGB values, times ``gain``), black (none) through
    red and yellow to white (``>= 1 / gain``)."""
    d = np.linalg.norm(np.asarray(a, np.float64) - np.asarray(b, np.float64), axis=-1)
    x = np.clip(d * gain / np.sqrt(3.0) * 3.0, 0.0, 3.0)
    return np.stack([np.clip(x, 0, 1), np.clip(x - 1, 0, 1), np.clip(x - 2, 0, 1)], axis=-1)
