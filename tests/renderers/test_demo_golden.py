"""Golden images: the demo scene through the front door, byte for byte.

``tests/data/golden/`` holds the PNGs (``RenderResult.save``) of

* ``demo_relaxed_512x512_gl.png``: the embedded default dataset with its
  registered scene at 32 regions, 512 x 512, OpenGL: the relaxed image of
  ``slicer demo`` and the output of ``slicer render default --out x.png``;
* ``default_96x80_software.png``: the same scene in software at 96 x 80
  (``slicer render default --renderer software --size 96x80 --out x.png``).

Both are the images of the code before the architecture refactor (their
SHA-256 below). To regenerate after an *intended* change of the images, see
``tests/data/golden/README.md``.
"""

import hashlib
from pathlib import Path

import numpy as np
import pytest

import slicer
from slicer.images import difference_image, load_png, save_png

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden"
GL_PNG = GOLDEN / "demo_relaxed_512x512_gl.png"
SOFTWARE_PNG = GOLDEN / "default_96x80_software.png"
#: SHA-256 of the images before the refactor (``render_default`` and
#: ``render_default_sw`` of the bit-identity capture).
SHA256 = {GL_PNG.name: "93ab71e3d22061397a8846571a38811a0fcc9591f8360cc8adb629126136a980",
          SOFTWARE_PNG.name: "cc148f795339423bc674d42624f28d9b9dfabc009fe4d6d45f963a94816311ba"}
#: The GL driver the golden GL image was made with (bytes depend on the driver).
GOLDEN_GL_RENDERER = "llvmpipe"


def assert_same_png(result, golden, tmp_path):
    """``result.save`` writes exactly the bytes of ``golden`` (else both images and
    their difference are left in ``tmp_path``)."""
    out = Path(result.save(tmp_path / golden.name))
    if out.read_bytes() != golden.read_bytes():
        a, b = load_png(golden), load_png(out)
        diff = tmp_path / f"diff_{golden.name}"
        if a.shape == b.shape:
            save_png(diff, difference_image(a, b, gain=50))
            worst = np.abs(a - b).max() * 255
        else:
            worst = f"shape {b.shape} != {a.shape}"
        pytest.fail(f"{golden.name}: the image changed (largest difference {worst} of 255); "
                    f"new image {out}, difference {diff}")


@pytest.mark.parametrize("golden", [GL_PNG, SOFTWARE_PNG], ids=lambda p: p.name)
def test_golden_files_are_the_pre_refactor_images(golden):
    assert hashlib.sha256(golden.read_bytes()).hexdigest() == SHA256[golden.name]


def test_demo_scene_gl_is_byte_identical(gl_context, tmp_path):
    from slicer.renderers.gl import context_info
    name = context_info()["GL_RENDERER"] or ""
    if GOLDEN_GL_RENDERER not in name:
        pytest.skip(f"the golden GL image was made with {GOLDEN_GL_RENDERER}; this context "
                    f"is {name!r} (bytes depend on the driver)")
    res = slicer.render("default", regions=32, size=(512, 512), renderer="gl")
    assert res.meta["renderer"] == "gl" and res.n_planes == 32
    assert_same_png(res, GL_PNG, tmp_path)
    # the demo's own scene object (registered defaults), given as the source
    scene = slicer.Scene(source="default").with_defaults(slicer.datasets.load_scene("default"))
    assert_same_png(slicer.render(scene, regions=32, size=(512, 512), renderer="gl"), GL_PNG,
                    tmp_path)


def test_default_scene_software_is_byte_identical(tmp_path):
    res = slicer.render("default", size=(96, 80), renderer="software")
    assert res.meta["renderer"] == "software" and res.n_planes == 32
    assert_same_png(res, SOFTWARE_PNG, tmp_path)
