"""Helpers for users' own pytest suites: image assertions and fixtures.

Use in a test module::

    from slicer.testing import assert_images_close

    def test_my_renderer(dataset):
        mesh = dataset("spx")                      # skips if the data is absent
        ...
        assert_images_close(reference.rgba, image.rgba, max_delta_e_mean=0.5,
                            max_delta_e_p95=2.0, heatmap_path="spx_diff.png")

Fixtures (``gl_available``, ``gl_context``, ``gl_renderer``, ``dataset``, ``dataset_mesh``) come with the plugin:
add ``pytest_plugins = ["slicer.testing"]`` to your *root* ``conftest.py`` (or
import the fixtures into a test module: ``from slicer.testing import dataset``).

This module imports pytest lazily for :func:`assert_images_close` (so it works
in any test runner) and defines the fixtures only when pytest is importable.
"""

from __future__ import annotations

import os

from .constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE

__all__ = ["assert_images_close", "ImagesDiffer", "gl_available", "gl_context", "gl_renderer", "dataset",
           "dataset_mesh"]


class ImagesDiffer(AssertionError):
    """Raised by :func:`assert_images_close`; carries the metrics and heat map path."""

    def __init__(self, message, difference=None, heatmap_path=None):
        super().__init__(message)
        self.difference = difference
        self.heatmap_path = heatmap_path


def assert_images_close(reference, image, *, max_delta_e_mean=1.0, max_delta_e_p95=None,
                        min_ssim=None, heatmap_path=None, mask=None,
                        background=DEFAULT_BACKGROUND):
    """Assert that ``image`` is perceptually close to ``reference``.

    Parameters
    ----------
    reference, image : (h, w, 3|4) uint8 or float, or str/path of an image file
        Float RGBA is premultiplied (the renderers' ``rgba``); see
        :func:`slicer.colour.metrics.as_rgb`.
    max_delta_e_mean : float, optional
        Largest allowed mean CIEDE2000 (None: not checked). 1 is about a
        just-noticeable difference.
    max_delta_e_p95 : float, optional
        Largest allowed 95th percentile of CIEDE2000.
    min_ssim : float, optional
    heatmap_path : str or path, optional
        Where to write the Delta E heat map **on failure** (a PNG with a colour bar).
    mask : None, "foreground" or (h, w) bool
        Pixels to compare (see :func:`slicer.colour.metrics.compare`).

    Returns
    -------
    ImageDifference
        The metrics, when the assertion holds.

    Raises
    ------
    ImagesDiffer
        (an ``AssertionError``) naming every violated bound and the heat map.
    """
    from .colour.metrics import compare, load_image, write_heatmap

    ref = load_image(reference) if isinstance(reference, (str, os.PathLike)) else reference
    img = load_image(image) if isinstance(image, (str, os.PathLike)) else image
    r = compare(ref, img, background=background, mask=mask)
    failed = []
    if max_delta_e_mean is not None and not r.delta_e_mean <= max_delta_e_mean:
        failed.append(f"mean Delta E {r.delta_e_mean:.4f} > {max_delta_e_mean}")
    if max_delta_e_p95 is not None and not r.delta_e_p95 <= max_delta_e_p95:
        failed.append(f"p95 Delta E {r.delta_e_p95:.4f} > {max_delta_e_p95}")
    if min_ssim is not None and not r.ssim >= min_ssim:
        failed.append(f"SSIM {r.ssim:.5f} < {min_ssim}")
    if not failed:
        return r
    written = None
    if heatmap_path is not None:
        written = os.fspath(heatmap_path)
        d = os.path.dirname(os.path.abspath(written))
        os.makedirs(d, exist_ok=True)
        write_heatmap(written, r.delta_e, mask=None if mask is None else r.mask)
    msg = ("images differ: " + "; ".join(failed)
           + f" (max Delta E {r.delta_e_max:.3f}, PSNR {r.psnr:.2f} dB, SSIM {r.ssim:.5f}, "
             f"{r.n_pixels} pixels)")
    if written:
        msg += f"; heat map written to {written}"
    raise ImagesDiffer(msg, r, written)


# ------------------------------------------------------------------ fixtures
try:
    import pytest
except ImportError:  # pragma: no cover - pytest is a dev dependency
    pytest = None

if pytest is not None:
    @pytest.fixture(scope="session")
    def gl_available():
        """Skips the tests (and module fixtures) that need OpenGL when no headless
        context can be created; for fixtures wider than a function, which cannot
        request :func:`gl_context`. Rendering calls get a live context themselves."""
        from .errors import RenderError
        from .renderers.gl import get_context
        try:
            get_context()
        except RenderError as exc:
            pytest.skip(f"no OpenGL context: {exc}")
        return True

    @pytest.fixture
    def gl_context():
        """The shared headless OpenGL context (:func:`slicer.renderers.gl.get_context`,
        a live one: a new context if another GL user in the process invalidated
        it); skips the test, with the reason, when none can be created."""
        from .errors import RenderError
        from .renderers.gl import get_context
        try:
            return get_context()
        except RenderError as exc:
            pytest.skip(f"no OpenGL context: {exc}")

    @pytest.fixture
    def gl_renderer(gl_context):
        """A factory ``gl_renderer(size=(w, h), **kwargs) -> Renderer`` (keyword
        arguments as :class:`slicer.renderers.gl.Renderer`'s) on the shared context;
        every renderer it made is released after the test. Skips as
        :func:`gl_context` does."""
        from .renderers.gl import Renderer
        made = []

        def make(size=DEFAULT_IMAGE_SIZE, **kwargs):
            r = Renderer(size, **kwargs)
            made.append(r)
            return r

        yield make
        for r in made:
            r.release()

    @pytest.fixture(scope="session")
    def dataset():
        """A factory ``dataset(name, **kwargs) -> TetMesh`` that loads a registered
        dataset (:func:`slicer.io.load_mesh`), caching it for the session, and skips
        the test with a reason when its files are absent (``$SLICER_DATA``)."""
        cache = {}

        def load(name, **kwargs):
            key = (name, tuple(sorted(kwargs.items())))
            if key not in cache:
                from .errors import DatasetError
                from .io import datasets, load_mesh
                if name != "default":
                    try:
                        present = datasets.is_present(name)
                    except DatasetError as exc:
                        pytest.skip(f"dataset {name!r}: {exc}")
                    if not present:
                        where = os.environ.get("SLICER_DATA", "unset")
                        pytest.skip(f"dataset {name!r} is not present (SLICER_DATA={where}); "
                                    f"see slicer datasets")
                try:
                    cache[key] = load_mesh(name, **kwargs)
                except DatasetError as exc:
                    pytest.skip(f"dataset {name!r} cannot be loaded: {exc}")
            return cache[key]

        return load

    @pytest.fixture
    def dataset_mesh(request, dataset):
        """The mesh of the dataset named by indirect parametrisation::

            @pytest.mark.parametrize("dataset_mesh", ["spx", "bluntfin"], indirect=True)
            def test_x(dataset_mesh): ...
        """
        return dataset(request.param)
