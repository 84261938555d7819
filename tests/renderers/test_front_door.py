"""``slicer.render``, the front door: every kind of source gives the image the
explicit calls give, and bad requests are RenderErrors.

Runs on the software renderer (small images), so it needs no GL context.
"""

import numpy as np
import pytest

import slicer
from slicer.errors import RenderError
from slicer.renderers.software import composite_stack
from slicer.slicing import slice_mesh
from slicer.colour.transfer import default_transfer
from slicer.model.view import View

SIZE = (24, 20)


def soft(source, *args, **kw):
    return slicer.render(source, *args, size=SIZE, renderer="software", **kw)


def test_a_name_a_scene_and_its_toml_file_give_the_same_image(tmp_path):
    by_name = soft("default")
    scene = slicer.datasets.load_scene("default")
    by_scene = soft(scene)
    by_file = soft(scene.save(tmp_path / "default.toml"))
    assert by_name.alpha.max() > 0.1 and by_name.n_planes == 32
    np.testing.assert_array_equal(by_scene.rgba, by_name.rgba)
    np.testing.assert_array_equal(by_file.rgba, by_name.rgba)
    assert by_name.meta["scene"].source == "default"
    assert by_name.meta["renderer"] == "software"


def test_a_mesh_and_its_stack_give_the_compositors_image(default_mesh):
    """Mesh, view, tf and regions: the software compositor of ``slice_mesh``'s stack,
    whether the front door slices or is given the stack."""
    view = View.default(default_mesh, azimuth=30)
    tf = default_transfer(default_mesh)
    stack = slice_mesh(default_mesh, view, 8)
    want = composite_stack(stack, view, tf, SIZE)
    from_mesh = soft(default_mesh, view, tf, regions=8)
    from_stack = soft(stack, view, tf)
    np.testing.assert_array_equal(from_mesh.rgba, want.rgba)
    np.testing.assert_array_equal(from_stack.rgba, want.rgba)
    assert from_mesh.n_triangles == stack.n_triangles and from_mesh.meta["stack"] is not stack
    assert from_stack.meta["stack"] is stack and from_mesh.seconds["slice"] > 0


def test_a_preset_name_is_the_default_transfer_of_that_preset(default_mesh):
    view = View.default(default_mesh)
    a = soft(default_mesh, view, "coolwarm", regions=6)
    b = soft(default_mesh, view, default_transfer(default_mesh, name="coolwarm"), regions=6)
    np.testing.assert_array_equal(a.rgba, b.rgba)
    assert a.meta["tf"] == b.meta["tf"]
    assert not np.array_equal(a.rgba, soft(default_mesh, view, "viridis", regions=6).rgba)


def test_an_unset_range_becomes_the_fields_range(default_mesh):
    from dataclasses import replace
    tf = replace(default_transfer(default_mesh), range=None)
    res = soft(default_mesh, View.default(default_mesh), tf, regions=4)
    assert res.meta["tf"].range == default_mesh.field_range("scalar")


def test_lod_decimates_first_and_is_timed(default_mesh):
    view = View.default(default_mesh)
    full = soft(default_mesh, view, regions=4)
    coarse = soft(default_mesh, view, regions=4, lod=0.5)
    assert coarse.seconds["lod"] > 0 and "lod" not in full.seconds
    assert 0.3 * full.n_triangles < coarse.n_triangles < 0.7 * full.n_triangles


@pytest.mark.parametrize("kwargs, match", [
    ({"renderer": "vulkan"}, "renderer must be one of"),
    ({"renderer": "software", "slicing": "gpu"}, "needs the OpenGL renderer"),
    ({"renderer": "software", "tf": 3}, "preset name"),
    ({"renderer": "software", "size": (0, 4)}, "size"),
])
def test_bad_requests_are_render_errors(default_mesh, kwargs, match):
    with pytest.raises(RenderError, match=match):
        slicer.render(default_mesh, View.default(default_mesh), regions=2, **kwargs)


def test_a_stack_needs_its_view_and_tf(default_mesh):
    view = View.default(default_mesh)
    stack = slice_mesh(default_mesh, view, 2)
    with pytest.raises(RenderError, match="view it was sliced with"):
        slicer.render(stack, renderer="software")
    with pytest.raises(RenderError, match="transfer function"):
        slicer.render(stack, view, renderer="software")
