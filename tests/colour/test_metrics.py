"""Image metrics: CIEDE2000 against published data, PSNR, SSIM against a direct sum."""

import math

import numpy as np
import pytest

from slicer.colour import metrics
from slicer.colour.metrics import ImageError, compare, delta_e, psnr, ssim

# Sharma, Wu & Dalal (2005), "The CIEDE2000 color-difference formula: implementation
# notes, supplementary test data, and mathematical observations", Table 1 (pair number,
# Lab 1, Lab 2, Delta E 2000).
SHARMA = [
    (1, (50.0000, 2.6772, -79.7751), (50.0000, 0.0000, -82.7485), 2.0425),
    (2, (50.0000, 3.1571, -77.2803), (50.0000, 0.0000, -82.7485), 2.8615),
    (7, (50.0000, 0.0000, 0.0000), (50.0000, -1.0000, 2.0000), 2.3669),
    (17, (50.0000, 2.5000, 0.0000), (73.0000, 25.0000, -18.0000), 27.1492),
]


def _lab_to_srgb(lab):
    return metrics.lab_to_srgb(lab)


@pytest.mark.parametrize("num, lab1, lab2, expected", SHARMA)
def test_ciede2000_published_pairs(num, lab1, lab2, expected):
    """The Delta E the module computes from Lab equals Sharma's table to 4 decimals."""
    import colour
    d = float(colour.delta_E(np.array(lab1), np.array(lab2), method="CIE 2000"))
    assert d == pytest.approx(expected, abs=5e-5)


@pytest.mark.parametrize("num, lab1, lab2, expected", [p for p in SHARMA if p[0] in (7, 17)])
def test_ciede2000_through_images(num, lab1, lab2, expected):
    """In-gamut pairs, turned into 1x1 sRGB images, give the published Delta E through the
    whole sRGB -> Lab -> CIEDE2000 path of :func:`delta_e`."""
    a = _lab_to_srgb(lab1).reshape(1, 1, 3)
    b = _lab_to_srgb(lab2).reshape(1, 1, 3)
    assert np.all((a >= 0) & (a <= 1)) and np.all((b >= 0) & (b <= 1))
    np.testing.assert_allclose(metrics.srgb_to_lab(a.reshape(3)), lab1, atol=1e-9)
    assert float(delta_e(a, b)[0, 0]) == pytest.approx(expected, abs=5e-5)


def test_identical_images():
    rng = np.random.default_rng(0)
    img = rng.random((40, 50, 3))
    r = compare(img, img)
    assert r.delta_e_mean == 0 and r.delta_e_p95 == 0 and r.delta_e_max == 0
    assert math.isinf(r.psnr) and r.psnr > 0
    assert r.ssim == pytest.approx(1.0, abs=1e-12)
    assert set(r.to_dict()) >= {"delta_e_mean", "delta_e_p95", "psnr", "ssim"}


def test_psnr_known_value():
    a = np.zeros((8, 8, 3))
    b = np.full((8, 8, 3), 0.1)
    assert psnr(a, b) == pytest.approx(20.0, abs=1e-9)  # MSE 0.01


def test_ssim_matches_direct_windowed_sum():
    """SSIM at an interior pixel equals the Gaussian-weighted statistics summed by hand."""
    rng = np.random.default_rng(1)
    x = rng.random((21, 23, 3))
    y = np.clip(x + 0.1 * rng.standard_normal(x.shape), 0, 1)
    smap = metrics.ssim_map(x, y)
    r = 5
    g = np.exp(-0.5 * (np.arange(-r, r + 1) / 1.5) ** 2)
    w = np.outer(g, g)
    w /= w.sum()
    i, j = 10, 11
    vals = []
    for c in range(3):
        px = x[i - r:i + r + 1, j - r:j + r + 1, c]
        py = y[i - r:i + r + 1, j - r:j + r + 1, c]
        mx, my = (w * px).sum(), (w * py).sum()
        vx = (w * (px - mx) ** 2).sum()
        vy = (w * (py - my) ** 2).sum()
        cxy = (w * (px - mx) * (py - my)).sum()
        c1, c2 = 0.01 ** 2, 0.03 ** 2
        vals.append((2 * mx * my + c1) * (2 * cxy + c2) / ((mx ** 2 + my ** 2 + c1) * (vx + vy + c2)))
    assert smap[i, j] == pytest.approx(np.mean(vals), abs=1e-12)
    assert 0 < ssim(x, y) < 1


def test_ssim_decreases_with_noise():
    rng = np.random.default_rng(2)
    x = rng.random((32, 32, 3)) * 0.5 + 0.25
    s = [ssim(x, np.clip(x + k * rng.standard_normal(x.shape), 0, 1)) for k in (0.01, 0.05, 0.2)]
    assert s[0] > s[1] > s[2]


def test_premultiplied_rgba_composited_over_background():
    rgba = np.zeros((2, 2, 4))
    rgba[0, 0] = [0.25, 0.0, 0.0, 0.5]
    rgb = metrics.as_rgb(rgba, background=(0.0, 0.0, 1.0))
    np.testing.assert_allclose(rgb[0, 0], [0.25, 0.0, 0.5])
    np.testing.assert_allclose(rgb[1, 1], [0.0, 0.0, 1.0])
    u8 = np.zeros((1, 1, 4), np.uint8)
    u8[0, 0] = [255, 0, 0, 51]  # straight alpha 0.2
    np.testing.assert_allclose(metrics.as_rgb(u8, (0, 0, 0))[0, 0], [0.2, 0, 0])


def test_foreground_mask_restricts_comparison():
    a = np.zeros((10, 10, 3))
    b = np.zeros((10, 10, 3))
    a[2:4, 2:4] = 0.5
    b[2:4, 2:4] = 0.6
    full = compare(a, b, mask="all")
    fg = compare(a, b)                     # the default: the foreground
    assert compare(a, b, mask=None).n_pixels == 100
    assert fg.n_pixels == 4 and full.n_pixels == 100
    assert fg.delta_e_mean == pytest.approx(full.delta_e_mean * 25)
    assert fg.delta_e_p95 > 0 and full.delta_e_p95 == 0


def test_bad_inputs_raise():
    with pytest.raises(ImageError, match="differ in size"):
        compare(np.zeros((4, 4, 3)), np.zeros((4, 5, 3)))
    with pytest.raises(ImageError, match="shape"):
        compare(np.zeros((4, 4)), np.zeros((4, 4)))
    with pytest.raises(ImageError, match="NaN"):
        compare(np.full((2, 2, 3), np.nan), np.zeros((2, 2, 3)))
    with pytest.raises(ImageError, match="mask"):
        compare(np.zeros((2, 2, 3)), np.zeros((2, 2, 3)), mask="everything")


def test_heatmap_written(tmp_path):
    rng = np.random.default_rng(3)
    d = delta_e(rng.random((30, 40, 3)), rng.random((30, 40, 3)))
    p = metrics.write_heatmap(tmp_path / "h.png", d)
    img = metrics.load_image(p)
    assert img.ndim == 3 and img.shape[0] > 100 and img.std() > 0


def test_png_round_trip(tmp_path):
    from PIL import Image
    rng = np.random.default_rng(4)
    u8 = (rng.random((6, 7, 3)) * 255).astype(np.uint8)
    Image.fromarray(u8).save(tmp_path / "x.png")
    back = metrics.load_image(tmp_path / "x.png")
    np.testing.assert_array_equal(back, u8)
    assert compare(back, u8).delta_e_max == 0


# -------------------------------------------------------------- slicer.testing
from slicer.testing import ImagesDiffer, assert_images_close  # noqa: E402


def test_assert_images_close_passes_and_fails_with_heatmap(tmp_path):
    rng = np.random.default_rng(5)
    a = rng.random((20, 20, 3)) * 0.5
    r = assert_images_close(a, a, max_delta_e_mean=0.0, max_delta_e_p95=0.0, min_ssim=1.0)
    assert r.delta_e_mean == 0
    b = np.clip(a + 0.2, 0, 1)
    heat = tmp_path / "sub" / "diff.png"
    with pytest.raises(ImagesDiffer, match="mean Delta E .* > 1.0.*heat map written") as err:
        assert_images_close(a, b, max_delta_e_mean=1.0, max_delta_e_p95=100, heatmap_path=heat)
    assert heat.is_file() and err.value.heatmap_path == str(heat)
    assert err.value.difference.delta_e_mean > 1.0
    assert isinstance(err.value, AssertionError)
    # no heat map is written when the images are close
    ok = tmp_path / "ok.png"
    assert_images_close(a, a, heatmap_path=ok)
    assert not ok.exists()


def test_dataset_fixture_loads_or_skips(dataset):
    mesh = dataset("spx")
    assert mesh.n_tets == 12936
    assert dataset("spx") is mesh  # cached for the session


def test_gl_fixtures_use_the_shared_context(gl_context, gl_renderer):
    """``gl_context`` is the context every renderer draws with, at OpenGL 3.3 or later."""
    from slicer.renderers.gl import get_context, shared_renderer
    assert gl_context is get_context()
    assert gl_context.version_code >= 330
    r = gl_renderer((4, 3))
    assert r.ctx is gl_context and r.size == (4, 3) and not r._released
    assert shared_renderer((4, 4)).ctx is gl_context


GL_FIXTURE_TESTS = """
import pytest

from slicer.errors import RenderError
from slicer.renderers import gl

made = []


def test_factory(gl_renderer):
    made.append(gl_renderer((8, 8), dtype="f2"))
    assert made[0].dtype == "f2" and not made[0]._released


def test_released_after_the_test():
    assert made and made[0]._released


@pytest.fixture
def no_gl(monkeypatch):
    def fail():
        raise RenderError("no display here")
    monkeypatch.setattr(gl, "get_context", fail)


def test_skips_without_a_context(no_gl, request):
    request.getfixturevalue("gl_context")
"""


def test_gl_fixtures_release_and_skip_with_the_reason(pytester, gl_context):
    """Renderers from ``gl_renderer`` are released after their test; without a
    context ``gl_context`` skips (not fails) and says why. The context is
    session-scoped, so the skip is checked in a session that has not made it."""
    pytester.makeconftest('pytest_plugins = ["slicer.testing"]\n')
    pytester.makepyfile(GL_FIXTURE_TESTS)
    # (pytest-playwright's soft-assertion scope does not nest: keep it out of the inner run)
    result = pytester.runpytest_inprocess("-rs", "-p", "no:cacheprovider", "-p", "no:playwright",
                                          "-k", "factory or released")
    result.assert_outcomes(passed=2)
    result = pytester.runpytest_inprocess("-rs", "-p", "no:cacheprovider", "-p", "no:playwright",
                                          "-k", "skips_without")
    result.assert_outcomes(skipped=1)
    result.stdout.fnmatch_lines(["*no OpenGL context: no display here*"])


# -------------------------------------------------- numbers pinned before the library switch
# compare() of each case below, computed by the hand-written NumPy/SciPy SSIM and the sRGB -> Lab
# conversion with the matrix's white (XYZ of RGB 1, 1, 1, not exactly D65) that this module used
# before SSIM came from scikit-image and sRGB <-> Lab from slicer.colour.colorspace. "ssim_map_px": the
# map at the corner, at (h // 2, w // 3) and at (h - 1, w - 2).
PINNED = {
    "default_r8_r32": {
        "ssim": 0.92205882989281,
        "ssim_map_px": [1.0, 0.9756295085512697, 1.0],
        "psnr": 29.43782983875668,
        "n_pixels": 6912,
        "delta_e_mean": 1.0012998000445368,
        "delta_e_p95": 6.669625146961064,
        "delta_e_max": 34.78389016313331,
    },
    "default_r8_r32_fg": {
        "ssim": 0.8096495203356587,
        "ssim_map_px": [1.0, 0.9756295085512697, 1.0],
        "psnr": 22.521645750886364,
        "n_pixels": 1406,
        "delta_e_mean": 4.9224638818690165,
        "delta_e_p95": 13.589375239350755,
        "delta_e_max": 34.78389016313331,
    },
    "noise_40x50": {
        "ssim": 0.9635006988103061,
        "ssim_map_px": [0.9644672492508451, 0.9600696213768373, 0.9684775152497292],
        "psnr": 22.288886522793206,
        "n_pixels": 2000,
        "delta_e_mean": 7.894080589178235,
        "delta_e_p95": 19.510469189920975,
        "delta_e_max": 45.45277078109287,
    },
    "small_8x9": {
        "ssim": 0.9266956526252916,
        "ssim_map_px": [0.9491439697253189, 0.9238860741753095, 0.9334254682334026],
        "psnr": 19.893435451937307,
        "n_pixels": 72,
        "delta_e_mean": 10.700477015887223,
        "delta_e_p95": 23.171022549737124,
        "delta_e_max": 31.89579297265038,
    },
    "rgba_premult_bg": {
        "ssim": 0.9915565662172907,
        "ssim_map_px": [0.9935634420677407, 0.9920660913418099, 0.9908841637809491],
        "psnr": 32.954986955078304,
        "n_pixels": 720,
        "delta_e_mean": 1.9284771906142617,
        "delta_e_p95": 3.6372729495846743,
        "delta_e_max": 4.136764730766365,
    },
    "tiny_3x2": {
        "ssim": 0.9367132304214768,
        "ssim_map_px": [0.9415141574976774, 0.936449002128264, 0.9244834882953886],
        "psnr": 19.93346093092368,
        "n_pixels": 6,
        "delta_e_mean": 12.191692272840031,
        "delta_e_p95": 18.724212578176285,
        "delta_e_max": 18.915980194225092,
    },
}


# (mean, p95, max) CIEDE2000 of the same cases with CIELAB's reference white at D65, sRGB's white
# point (slicer.colour.colorspace), as the transfer functions' CIELAB always had it.
DELTA_E_D65 = {
    "default_r8_r32": (1.0012950343190115, 6.669591759422758, 34.78503938599833),
    "default_r8_r32_fg": (4.922440453209821, 13.5894118836861, 34.78503938599833),
    "noise_40x50": (7.894031009280534, 19.509920330575433, 45.45179389113951),
    "small_8x9": (10.700442672473361, 23.170909684244453, 31.89660142114619),
    "rgba_premult_bg": (1.9284817455875756, 3.6372619516757676, 4.136764389166632),
    "tiny_3x2": (12.191491633896192, 18.723741438361476, 18.915489379248285),
}


def _pinned_cases():
    """(name, reference, image, compare keywords): two renders of the default mesh (8 and 32
    z-regions, software renderer, 96 x 72, stored as PNG) and synthetic images, one smaller
    than the 11 x 11 window and one smaller than its radius."""
    from pathlib import Path
    here = Path(__file__).parents[1] / "data" / "metrics"
    a = metrics.load_image(here / "default_r8.png")
    b = metrics.load_image(here / "default_r32.png")
    yield "default_r8_r32", a, b, {}
    yield "default_r8_r32_fg", a, b, {"mask": "foreground"}
    rng = np.random.default_rng(12)
    x = rng.random((40, 50, 3))
    y = np.clip(x + 0.08 * rng.standard_normal(x.shape), 0, 1)
    yield "noise_40x50", x, y, {}
    s = rng.random((8, 9, 3))
    t = np.clip(s + 0.1 * rng.standard_normal(s.shape), 0, 1)
    yield "small_8x9", s, t, {}
    al = rng.random((24, 30, 1))
    p = np.concatenate([rng.random((24, 30, 3)) * al, al], axis=-1)
    q = p.copy()
    q[..., :3] = np.clip(q[..., :3] * 0.9 + 0.02, 0, q[..., 3:4])
    yield "rgba_premult_bg", p, q, {"background": (0.2, 0.3, 0.4)}
    u = rng.random((3, 2, 3))
    yield "tiny_3x2", u, np.clip(u + 0.1 * rng.standard_normal(u.shape), 0, 1), {}


@pytest.mark.parametrize("name, reference, image, kw", list(_pinned_cases()),
                         ids=[c[0] for c in _pinned_cases()])
def test_ssim_and_psnr_unchanged(name, reference, image, kw):
    """SSIM (mean and map, borders included) and PSNR give the pinned numbers."""
    want = PINNED[name]
    r = compare(reference, image, **{"mask": "all", **kw})
    assert r.n_pixels == want["n_pixels"]
    assert r.ssim == pytest.approx(want["ssim"], abs=1e-9)
    assert r.psnr == pytest.approx(want["psnr"], abs=1e-9)
    sm = metrics.ssim_map(reference, image, background=kw.get("background", (0.0, 0.0, 0.0)))
    h, w = sm.shape
    got = [sm[0, 0], sm[h // 2, w // 3], sm[h - 1, w - 2]]
    np.testing.assert_allclose(got, want["ssim_map_px"], rtol=0, atol=1e-9)


def test_ssim_is_scikit_image_mean_without_mask():
    """Without a mask, the mean over the interior is scikit-image's own mean SSIM."""
    from skimage.metrics import structural_similarity
    rng = np.random.default_rng(7)
    x = rng.random((30, 41, 3))
    y = np.clip(x + 0.05 * rng.standard_normal(x.shape), 0, 1)
    want = structural_similarity(x, y, channel_axis=-1, data_range=1.0, gaussian_weights=True,
                                 sigma=1.5, use_sample_covariance=False)
    assert ssim(x, y) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("name, reference, image, kw", list(_pinned_cases()),
                         ids=[c[0] for c in _pinned_cases()])
def test_delta_e_pinned(name, reference, image, kw):
    """CIEDE2000 gives the pinned D65 numbers, and moving CIELAB's white from the matrix's
    white to D65 moved the reported mean and p95 by less than 1e-3, the max by less than 2e-3."""
    r = compare(reference, image, **{"mask": "all", **kw})
    got = np.array([r.delta_e_mean, r.delta_e_p95, r.delta_e_max])
    np.testing.assert_allclose(got, DELTA_E_D65[name], rtol=0, atol=1e-9)
    before = np.array([PINNED[name][k] for k in ("delta_e_mean", "delta_e_p95", "delta_e_max")])
    assert np.all(np.abs(got - before) < [1e-3, 1e-3, 2e-3])
