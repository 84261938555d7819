"""Colour legends (scalar bars) for images and figures, drawn with matplotlib.

A legend shows what the colours mean: the field's name (and units, when known),
its range with ticks, the colour table, and the opacity curve beside it. It is
drawn as a panel of the image's height and appended on the right of the image,
so the rendered pixels are never covered (``slicer render --legend``, scene
``[image] legend = true``, :meth:`RenderResult.with_legend`).
"""

from __future__ import annotations

import numpy as np

#: Width of the legend panel as a fraction of the image height (at least
#: :data:`LEGEND_MIN_WIDTH` pixels).
LEGEND_WIDTH_FRACTION = 0.32
LEGEND_MIN_WIDTH = 120


def _text_color(background):
    """Black or white, whichever reads on ``background`` (sRGB luma)."""
    r, g, b = (float(c) for c in background[:3])
    return "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"


def colormap(tf, n=256):
    """The colour table of ``tf`` as a matplotlib ``ListedColormap`` and ``Normalize``."""
    from matplotlib.colors import ListedColormap, Normalize
    lut = np.clip(tf.lut(n)[:, :3], 0.0, 1.0)
    lo, hi = tf.range if tf.range is not None else (0.0, 1.0)
    return ListedColormap(lut, name=tf.name or "slicer"), Normalize(lo, hi)


def legend_label(field=None, units=None):
    """``field [units]``, or what there is of it."""
    label = field or "scalar"
    return f"{label} [{units}]" if units else label


def legend_panel(tf, height, *, field=None, units=None, background=(0.0, 0.0, 0.0),
                 width=None) -> np.ndarray:
    """A legend panel: colour bar with ticks over the range, the opacity curve beside it.

    Parameters
    ----------
    tf : TransferFunction
        With a range (``tf.range``); colours and opacity are its own.
    height : int
        Pixels (the image's height).
    field, units : str, optional
        The label.
    background : (3,) float
        sRGB background of the panel (the image's).
    width : int, optional
        Pixels (default :data:`LEGEND_WIDTH_FRACTION` of the height).

    Returns
    -------
    panel : (height, width, 3) float
        sRGB values in [0, 1].
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    height = int(height)
    width = int(width or max(LEGEND_MIN_WIDTH, round(LEGEND_WIDTH_FRACTION * height)))
    dpi = 100.0
    fg = _text_color(background)
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor=tuple(background[:3]))
    FigureCanvasAgg(fig)
    font = max(6.0, min(10.0, height / 55.0))
    cmap, norm = colormap(tf)
    lo, hi = norm.vmin, norm.vmax
    # the colour bar (left) and the opacity curve (right), sharing the scalar axis
    bar = fig.add_axes((0.10, 0.10, 0.17, 0.76))
    curve = fig.add_axes((0.66, 0.10, 0.26, 0.76), sharey=bar)
    values = np.linspace(lo, hi, 256)
    bar.imshow(values[::-1, None], aspect="auto", cmap=cmap, norm=norm,
               extent=(0.0, 1.0, lo, hi))
    bar.set_xticks([])
    bar.yaxis.tick_right()
    fig.text(0.5, 0.965, legend_label(field, units), color=fg, fontsize=font, ha="center",
             va="top")
    alpha = np.maximum(tf.lut(256)[:, 3], 0.0)             # per unit distance, not capped at 1
    curve.fill_betweenx(values, 0.0, alpha, color=fg, alpha=0.25, lw=0)
    curve.plot(alpha, values, color=fg, lw=1.0)
    curve.set_xlim(0.0, max(1e-6, float(alpha.max())) * 1.05)
    curve.set_xticks([])
    curve.set_xlabel("opacity", color=fg, fontsize=font * 0.85)
    curve.set_title(f"max {alpha.max():.3g}", color=fg, fontsize=font * 0.75)
    curve.tick_params(labelleft=False, left=False)
    for ax in (bar, curve):
        ax.set_facecolor(tuple(background[:3]))
        ax.tick_params(colors=fg, labelsize=font)
        for s in ax.spines.values():
            s.set_color(fg)
    bar.set_ylim(lo, hi)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba(), dtype=np.float64)[..., :3] / 255.0
    return rgba[:height, :width]


def with_legend(image, tf, *, field=None, units=None, background=(0.0, 0.0, 0.0)) -> np.ndarray:
    """``image`` ((h, w, 3) sRGB) with a :func:`legend_panel` appended on the right."""
    image = np.asarray(image, np.float64)
    panel = legend_panel(tf, image.shape[0], field=field, units=units, background=background)
    return np.concatenate([image, panel], axis=1)


def figure(result, *, legend=True, title=None, units=None, pyplot=False):
    """A matplotlib Figure of a :class:`RenderResult`: the image, a colour bar with the
    field's name and range, and the planes, ΔE (when known) and time in the title.

    Parameters
    ----------
    result : RenderResult
    legend : bool
        Draw the colour bar (needs ``result.meta["tf"]``).
    title : str, optional
        Replaces the default title.
    units : str, optional
        Shown after the field name (default ``result.meta["units"]``).
    pyplot : bool
        Make it a pyplot figure (for ``plt.show``); else a standalone Figure.
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.figure import Figure

    w, h = result.size
    scale = 5.0 / max(w, h)
    size = (w * scale + (1.4 if legend else 0.3), h * scale + 0.7)
    if pyplot:
        import matplotlib.pyplot as plt
        fig = plt.figure(figsize=size, dpi=100)
    else:
        fig = Figure(figsize=size, dpi=100)
    ax = fig.add_subplot()
    ax.imshow(np.clip(result.image, 0, 1), interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    tf = result.meta.get("tf")
    field = result.meta.get("field")
    if field is None and result.meta.get("stack") is not None:
        field = getattr(result.meta["stack"], "field", None)
    units = units or result.meta.get("units")
    if legend and tf is not None and tf.range is not None:
        cmap, norm = colormap(tf)
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, fraction=0.046, pad=0.03,
                     label=legend_label(field, units))
    ax.set_title(title if title is not None else figure_title(result), fontsize=9)
    fig.tight_layout()
    return fig


def figure_title(result) -> str:
    """``N planes · ΔE d · t s`` of a result, with what it knows."""
    parts = []
    if result.n_planes:
        parts.append(f"{result.n_planes:,} planes")
    de = result.meta.get("delta_e", result.meta.get("predicted_delta_e"))
    if de is not None:
        parts.append(f"ΔE {float(de):.2f}")
    t = result.seconds.get("total")
    if t:
        parts.append(f"{t:.2f} s")
    return " · ".join(parts)
