"""The viewer on the paper's scenario: ``quake-small`` (the generator at 1/64, 4 steps,
under a temporary ``$SLICER_CACHE``) opens as a store-backed series; orbiting slices
new views; a time step re-interpolates the slices of the view shown (no slicing) and
uploads only its scalars, and the frame equals the one sliced afresh at that step."""

from dataclasses import replace

import numpy as np
import pytest

from slicer.io import quake
from slicer.viewer import open_viewer
from slicer.viewer import frames as frames_module
from slicer.viewer.frames import FrameMaker
from slicer.viewer.scheduler import Job

pytestmark = pytest.mark.usefixtures("gl_context")

STEPS = 4
SIZE = (96, 96)


@pytest.fixture(scope="module")
def viewer(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SLICER_CACHE", str(tmp_path_factory.mktemp("cache")))
        mp.setenv(quake.STEPS_ENV, str(STEPS))
        yield open_viewer("quake-small", size=SIZE)


def _view_frame(maker, request, seq, planes=3):
    return maker.run(Job(seq, "view", seq, 0, "interactive", max_planes=planes), request,
                     lambda j: True)


def test_quake_opens_as_a_series_with_a_time_slider(viewer):
    assert viewer.series is not None and viewer.n_steps == STEPS
    assert viewer.mesh.n_tets == 1092114
    assert viewer.request.field == "velocity_magnitude"
    lo, hi = viewer.request.tf.range        # the range over every step, from the store's
    assert 0.0 <= lo < hi                   # per-step ranges


def test_orbiting_then_a_step_reinterpolates_and_uploads_only_scalars(viewer, monkeypatch):
    # (step 0 is t = 0: the wave has not started, every velocity is 0)
    maker = FrameMaker(viewer.series.mesh_at(1), series=viewer.series, step=1)
    try:
        base = replace(viewer.request, size=SIZE, step=1)
        for i, az in enumerate((0.0, 20.0, 40.0)):          # orbiting: a new view each
            f = _view_frame(maker, replace(base, view=base.view.azimuth(az)), i + 1)
            assert f.result.planes >= 1 and np.ptp(f.image) > 0
        request = replace(base, view=base.view.azimuth(40.0))
        stack0 = maker.stack
        sliced = []
        real = frames_module.slice_mesh
        monkeypatch.setattr(frames_module, "slice_mesh",
                            lambda *a, **k: sliced.append(1) or real(*a, **k))
        uploads = maker.renderer.uploads
        maker.set_step(3)
        redraw = maker.run(Job(10, "redraw", 3, 1, "interactive", level=maker.level),
                           replace(request, step=3), lambda j: True)
        assert not sliced                                   # re-interpolated, not sliced
        assert maker.stack.triangles is stack0.triangles    # the same slices
        assert maker.renderer.uploads == uploads and maker.scalar_uploads == 1
        # the scalars are step 3's field at the slice vertices ...
        want = stack0.interpolate(viewer.series.mesh_at(3), stack0.field)
        np.testing.assert_allclose(maker.stack.scalars, want, rtol=0, atol=1e-12)
        assert not np.allclose(maker.stack.scalars, stack0.scalars)
        # ... and the frame is the one drawn from those slices uploaded whole
        full = maker.renderer.render_stack(maker.stack, request.view, request.tf,
                                           background=request.background)
        np.testing.assert_array_equal(redraw.image,
                                      frames_module.fast_uint8(full.rgba, request.background))
    finally:
        maker.release()
