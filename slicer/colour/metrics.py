"""Image-quality metrics: CIEDE2000, PSNR, SSIM, and a Delta E heat map.

Images are ``(H, W, 3)`` or ``(H, W, 4)`` arrays, row 0 at the top, holding
sRGB-*encoded* values: ``uint8`` (0..255) or floats in ``[0, 1]``. A 4-channel
float image is the renderers' premultiplied RGBA; it is composited over a
background colour (default black) before comparison, exactly as a PNG is
written. A 4-channel ``uint8`` image is treated as straight (non-premultiplied)
RGBA, as PNG files store it.

* **CIEDE2000** (``delta_e``): sRGB -> CIE XYZ -> CIELAB (reference white
  D65, :func:`slicer.colour.colorspace.srgb_to_lab`) -> ``colour.delta_E(method="CIE
  2000")``, all through colour-science. Reported as the mean and the 95th
  percentile over the compared pixels. Delta E of about 1 is a just noticeable
  difference; 2.3 is the often quoted JND of CIE76.
* **PSNR**: ``10 log10(1 / MSE)`` over the encoded RGB values in ``[0, 1]``;
  identical images give ``inf``.
* **SSIM**: Wang, Bovik, Sheikh & Simoncelli (2004), scikit-image's
  ``structural_similarity`` with the paper's settings (``gaussian_weights=True,
  sigma=1.5, use_sample_covariance=False``, data range 1): an 11 x 11 Gaussian
  window, computed per RGB channel and averaged; the mean is taken over pixels
  at least 5 pixels from the border (the window's valid region, as Wang's
  reference code and scikit-image do).

``mask="foreground"`` compares only pixels where either image shows something
(alpha > 0 for RGBA input; otherwise a pixel differing from the background by
more than half an 8-bit step), so large empty borders do not dilute the mean.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .colorspace import lab_to_srgb, srgb_to_lab
from ..constants import DEFAULT_BACKGROUND, FOREGROUND_ALPHA, FOREGROUND_RGB_ATOL
from ..errors import ImageError
from ..types import ArrayLike, PathLike

__all__ = ["ImageDifference", "as_rgb", "foreground_mask", "delta_e", "psnr", "ssim",
           "ssim_map", "compare", "write_heatmap", "load_image", "srgb_to_lab",
           "lab_to_srgb"]


# --------------------------------------------------------------- inputs
def load_image(path: PathLike) -> np.ndarray:
    """Read a PNG (or any format Pillow reads) as an ``(H, W, 3|4)`` uint8 array."""
    from PIL import Image
    with Image.open(path) as f:
        im = f if f.mode in ("RGB", "RGBA") else f.convert("RGBA" if "A" in f.mode else "RGB")
        return np.asarray(im).copy()


def as_rgb(image: ArrayLike, background: ArrayLike = DEFAULT_BACKGROUND) -> np.ndarray:
    """An image as ``(H, W, 3)`` float64 sRGB-encoded values in ``[0, 1]``.

    Parameters
    ----------
    image : (h, w, 3) or (h, w, 4) uint8 or float
        Float RGBA is premultiplied (the renderers' output); uint8 RGBA is
        straight alpha (PNG). Either is composited over ``background``.
    background : (3,) float
        sRGB-encoded background colour in ``[0, 1]``.
    """
    a = np.asarray(image)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ImageError(f"an image must be (H, W, 3) or (H, W, 4), got shape {a.shape}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise ImageError(f"image is empty: shape {a.shape}")
    bg = np.asarray(background, np.float64).reshape(3)
    if np.issubdtype(a.dtype, np.integer):
        if a.min() < 0 or a.max() > 255:
            raise ImageError("integer images must hold 8-bit values 0..255")
        f = a.astype(np.float64) / 255.0
        if f.shape[2] == 4:
            al = f[..., 3:4]
            return f[..., :3] * al + bg * (1.0 - al)
        return f
    f = a.astype(np.float64)
    if not np.all(np.isfinite(f)):
        raise ImageError("image has NaN or infinite values")
    if f.shape[2] == 4:
        f = f[..., :3] + bg * (1.0 - f[..., 3:4])
    return np.clip(f, 0.0, 1.0)


def foreground_mask(image: ArrayLike, background: ArrayLike = DEFAULT_BACKGROUND) -> np.ndarray:
    """(h, w) bool: pixels that show something.

    RGBA input: alpha above :data:`~slicer.constants.FOREGROUND_ALPHA`; RGB
    input: any channel differs from ``background`` by more than
    :data:`~slicer.constants.FOREGROUND_RGB_ATOL` (half an 8-bit step).
    """
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] == 4:
        al = a[..., 3].astype(np.float64)
        if np.issubdtype(a.dtype, np.integer):
            al = al / 255.0
        return al > FOREGROUND_ALPHA
    rgb = as_rgb(a, background)
    bg = np.asarray(background, np.float64).reshape(3)
    return np.any(np.abs(rgb - bg) > FOREGROUND_RGB_ATOL, axis=-1)


def _pair(reference, image, background, mask):
    ref = as_rgb(reference, background)
    img = as_rgb(image, background)
    if ref.shape != img.shape:
        raise ImageError(f"images differ in size: {ref.shape[1]}x{ref.shape[0]} vs "
                         f"{img.shape[1]}x{img.shape[0]}")
    if mask is None or (isinstance(mask, str) and mask == "all"):
        m = np.ones(ref.shape[:2], bool)
    elif isinstance(mask, str):
        if mask != "foreground":
            raise ImageError(f"mask must be 'foreground', 'all' or a boolean array, got {mask!r}")
        m = foreground_mask(reference, background) | foreground_mask(image, background)
    else:
        m = np.asarray(mask, bool)
        if m.shape != ref.shape[:2]:
            raise ImageError(f"mask shape {m.shape} does not match the image {ref.shape[:2]}")
    return ref, img, m


# -------------------------------------------------------------- metrics
def delta_e(reference: ArrayLike, image: ArrayLike, *,
            background: ArrayLike = DEFAULT_BACKGROUND) -> np.ndarray:
    """(h, w) float64: CIEDE2000 colour difference of every pixel."""
    ref, img, _ = _pair(reference, image, background, None)
    import colour
    la, lb = srgb_to_lab(ref.reshape(-1, 3)), srgb_to_lab(img.reshape(-1, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = np.asarray(colour.delta_E(la, lb, method="CIE 2000"), np.float64)
    same = np.all(ref.reshape(-1, 3) == img.reshape(-1, 3), axis=1)
    d[same] = 0.0  # exactly 0, not the 1e-15 a round trip through Lab gives
    return d.reshape(ref.shape[:2])


def psnr(reference: ArrayLike, image: ArrayLike, *, background: ArrayLike = DEFAULT_BACKGROUND,
         mask: ArrayLike | Literal["foreground"] | None = None) -> float:
    """Peak signal-to-noise ratio in dB over encoded RGB in [0, 1]; ``inf`` if equal."""
    ref, img, m = _pair(reference, image, background, mask)
    if not m.any():
        return math.inf
    mse = float(np.mean((ref[m] - img[m]) ** 2))
    return math.inf if mse == 0 else 10.0 * math.log10(1.0 / mse)


#: scikit-image's settings for Wang et al.'s SSIM (its docstring's recipe; K1, K2 default).
_SSIM = {"gaussian_weights": True, "sigma": 1.5, "use_sample_covariance": False,
         "data_range": 1.0}
#: Radius of that window (scikit-image truncates the Gaussian at 3.5 sigma): 11 x 11.
_SSIM_RADIUS = 5


def ssim_map(reference: ArrayLike, image: ArrayLike, *,
             background: ArrayLike = DEFAULT_BACKGROUND) -> np.ndarray:
    """(h, w) float64: Wang et al.'s SSIM index at every pixel, averaged over RGB.

    scikit-image's ``structural_similarity(..., full=True)`` on the images
    padded by the window radius the way its Gaussian filter extends them
    (scipy's ``mode="reflect"`` is NumPy's ``"symmetric"``): the map is the
    same at every pixel as on the images themselves, and images smaller than
    the window work too.
    """
    from skimage.metrics import structural_similarity
    ref, img, _ = _pair(reference, image, background, None)
    r = _SSIM_RADIUS
    pad = ((r, r), (r, r), (0, 0))
    _, s = structural_similarity(np.pad(ref, pad, mode="symmetric"),
                                 np.pad(img, pad, mode="symmetric"),
                                 channel_axis=-1, full=True, **_SSIM)
    return s[r:-r, r:-r].mean(axis=-1)


def _ssim_interior(shape):
    r = _SSIM_RADIUS
    m = np.zeros(shape, bool)
    if shape[0] > 2 * r and shape[1] > 2 * r:
        m[r:shape[0] - r, r:shape[1] - r] = True
    else:
        m[:] = True
    return m


def ssim(reference: ArrayLike, image: ArrayLike, *, background: ArrayLike = DEFAULT_BACKGROUND,
         mask: ArrayLike | Literal["foreground"] | None = None) -> float:
    """Mean SSIM (Wang et al. 2004) over the interior pixels (and ``mask``)."""
    _, _, m = _pair(reference, image, background, mask)
    s = ssim_map(reference, image, background=background)
    m = m & _ssim_interior(m.shape)
    return float(s[m].mean()) if m.any() else 1.0


@dataclass(frozen=True)
class ImageDifference:
    """How far an image is from a reference.

    Attributes
    ----------
    delta_e_mean, delta_e_p95, delta_e_max : float
        CIEDE2000 over the compared pixels.
    psnr : float
        dB; ``inf`` for identical images.
    ssim : float
    n_pixels : int
        Pixels compared.
    delta_e : (h, w) float64
        The per-pixel map (0 outside the compared pixels).
    mask : (h, w) bool
    """

    delta_e_mean: float
    delta_e_p95: float
    delta_e_max: float
    psnr: float
    ssim: float
    n_pixels: int
    delta_e: np.ndarray
    mask: np.ndarray

    def to_dict(self) -> dict:
        """The JSON object of ``slicer compare`` (keys parsed by other tools)."""
        return {"delta_e_mean": self.delta_e_mean, "delta_e_p95": self.delta_e_p95,
                "psnr": self.psnr, "ssim": self.ssim, "delta_e_max": self.delta_e_max,
                "n_pixels": self.n_pixels}


def compare(reference: ArrayLike, image: ArrayLike, *,
            background: ArrayLike = DEFAULT_BACKGROUND,
            mask: ArrayLike | Literal["foreground", "all"] | None = "foreground") -> ImageDifference:
    """All metrics of ``image`` against ``reference``.

    Parameters
    ----------
    reference, image : (h, w, 3|4) uint8 or float
    background : (3,) float
        Composited under RGBA input.
    mask : "foreground", "all" (or None) or (h, w) bool
        Pixels to compare. The default, ``"foreground"``, is the pixels where
        either image differs from the background: the one mean Delta E of every
        study and benchmark (``docs/quality.md``). ``"all"`` averages over every
        pixel, background included.
    """
    _, _, m = _pair(reference, image, background, mask)
    d = delta_e(reference, image, background=background)
    d = np.where(m, d, 0.0)
    dm = d[m]
    return ImageDifference(
        delta_e_mean=float(dm.mean()) if dm.size else 0.0,
        delta_e_p95=float(np.percentile(dm, 95)) if dm.size else 0.0,
        delta_e_max=float(dm.max()) if dm.size else 0.0,
        psnr=psnr(reference, image, background=background, mask=m),
        ssim=ssim(reference, image, background=background, mask=m),
        n_pixels=int(m.sum()), delta_e=d, mask=m)


# -------------------------------------------------------------- heat map
def write_heatmap(path, delta_e_map, *, title=None, vmax=None, mask=None, dpi=100):
    """Write a heat map of a Delta E map with a colour bar (PNG via matplotlib).

    Parameters
    ----------
    path : str or path
    delta_e_map : (h, w) float
    title : str, optional
        Default: the mean and 95th percentile.
    vmax : float, optional
        Top of the colour scale (default: max(1, the 99.5th percentile)), so
        that heat maps of a series can share one scale.
    mask : (h, w) bool, optional
        Pixels outside it are drawn transparent-grey.
    """
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    d = np.asarray(delta_e_map, np.float64)
    if d.ndim != 2:
        raise ImageError(f"a Delta E map must be 2-D, got shape {d.shape}")
    m = np.ones(d.shape, bool) if mask is None else np.asarray(mask, bool)
    vals = d[m] if m.any() else np.zeros(1)
    if vmax is None:
        vmax = max(1.0, float(np.percentile(vals, 99.5)))
    if title is None:
        title = (f"CIEDE2000: mean {vals.mean():.3f}, p95 {np.percentile(vals, 95):.3f}, "
                 f"max {vals.max():.2f}")
    h, w = d.shape
    fig_w = 6.0
    fig, ax = plt.subplots(figsize=(fig_w, fig_w * h / w * 0.9 + 0.4), dpi=dpi)
    shown = np.ma.masked_array(d, ~m)
    cmap = matplotlib.colormaps["magma"].with_extremes(bad=(0.5, 0.5, 0.5))
    im = ax.imshow(shown, cmap=cmap, vmin=0.0, vmax=vmax, interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=9)
    cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
    cb.set_label("CIEDE2000 $\\Delta E$")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
