"""The GL thread's frames: refinement ends at exactly what slicer render draws."""

from dataclasses import replace

import numpy as np
import pytest

import slicer
from slicer.planes.progressive import voronoi_spacing
from slicer.images import to_uint8
from slicer.viewer import open_viewer
from slicer.viewer.frames import Cancelled, FrameMaker, clip_stack, subsample
from slicer.viewer.glthread import GLThread
from slicer.viewer.scheduler import Job
from slicer.viewer.session import scene_for
from slicer.planes.regions import ZRegions

SIZE = (160, 160)

pytestmark = pytest.mark.usefixtures("gl_context")


@pytest.fixture(scope="module")
def viewer():
    return open_viewer("default", size=SIZE, azimuth=30.0, elevation=20.0)


def _refine(maker, request, frames, look=0):
    """Refinement passes of the current view down to level 0, appended to ``frames``."""
    while maker.level > 0:        # (the ladder may be planned again on the way)
        level = maker.level - 1
        state = "still" if level == 0 else "refining"
        frames.append(maker.run(Job(2 + len(frames), "refine", 1, look, state,
                                    "png" if level == 0 else "jpeg", level=level),
                                request, lambda j: True))
    return frames


def _refine_to_still(maker, request, max_planes=5):
    frames = [maker.run(Job(1, "view", 1, 0, "interactive", max_planes=max_planes), request,
                        lambda j: True)]
    lad = frames[0].ladder
    _refine(maker, request, frames)
    if lad.top == 0:
        frames.append(maker.run(Job(9, "still", 1, 0, "still", "png"), request,
                                lambda j: True))
    return frames


def test_the_refined_still_is_slicer_render_of_its_scene(viewer):
    maker = FrameMaker(viewer.mesh)
    try:
        request = replace(viewer.request, quality=97)
        frames = _refine_to_still(maker, request)
        planes = [f.result.planes for f in frames]
        assert planes[0] <= 5 and planes == sorted(planes) and planes[-1] == 97
        scene = scene_for(viewer.base_scene, request, frames[-1].ladder)
        assert scene.regions == 97
        ref = slicer.render(scene, renderer="gl")
        want = to_uint8(ref.image)
        got = frames[-1].image
        diff = np.abs(got.astype(int) - want.astype(int))
        assert diff.max() <= 1 and np.count_nonzero(diff) <= 1e-3 * diff.size
        assert ref.n_triangles == frames[-1].result.triangles
        # and the scene survives its TOML round trip
        s2 = slicer.Scene.from_dict(scene.to_dict())
        assert slicer.render(s2, renderer="gl").n_triangles == ref.n_triangles
    finally:
        maker.release()


def test_a_view_between_ladder_levels_draws_its_planes_off_the_ladder(viewer):
    from slicer.planes.spacing import depth_range
    maker = FrameMaker(viewer.mesh)
    try:
        # 301 planes: levels of 301, 151, 75, 38, 19, 9, ...; 15 allowed: level 5 draws 9
        request = replace(viewer.request, quality=301)
        first = maker.run(Job(1, "view", 1, 0, "interactive", max_planes=15), request,
                          lambda j: True)
        lad = first.ladder
        assert lad.count(lad.top) == 9 and first.result.planes == 15 and maker.off_ladder
        z0, z1 = depth_range(viewer.mesh, request.view)
        direct = slicer.slice_mesh(viewer.mesh, request.view, ZRegions.uniform_regions(z0, z1, 15))
        np.testing.assert_array_equal(maker.stack.plane_depths, direct.plane_depths)
        assert maker.stack.n_triangles == direct.n_triangles
        # an edit of the same view redraws those slices, slicing nothing
        edit = maker.run(Job(2, "redraw", 1, 1, "interactive", level=lad.top),
                         replace(request, background=(0.2, 0.2, 0.2)), lambda j: True)
        assert edit.result.planes == 15 and edit.result.sliced == 0
        # refining slices the ladder from its top level on: the still is slicer render's
        frames = _refine(maker, request, [first], look=1)
        assert not maker.off_ladder
        planes = [f.result.planes for f in frames]
        assert planes == sorted(planes) and planes[1] == lad.count(lad.top - 1)
        scene = scene_for(viewer.base_scene, request, frames[-1].ladder)
        want = to_uint8(slicer.render(scene, renderer="gl").image)
        assert np.abs(frames[-1].image.astype(int) - want.astype(int)).max() <= 1
    finally:
        maker.release()


def test_a_view_near_a_ladder_level_stays_on_it(viewer):
    maker = FrameMaker(viewer.mesh)
    try:
        request = replace(viewer.request, quality=301)
        f = maker.run(Job(1, "view", 1, 0, "interactive", max_planes=11), request,
                      lambda j: True)
        assert f.result.planes == 9 and not maker.off_ladder      # 9 >= 0.8 x 11
    finally:
        maker.release()


def test_a_clipped_still_is_slicer_render_with_its_clip(viewer):
    maker = FrameMaker(viewer.mesh)
    try:
        request = replace(viewer.request, quality=80, clip=(0.25, 0.7),
                          tf=viewer.request.tf.with_range(0.1, 0.9))
        frames = _refine_to_still(maker, request, max_planes=4)
        scene = scene_for(viewer.base_scene, request, frames[-1].ladder)
        assert scene.clip is not None and scene.regions == 80
        ref = slicer.render(scene, renderer="gl")
        assert 0 < ref.n_planes < 80 and ref.n_planes == frames[-1].result.planes
        assert np.abs(to_uint8(ref.image).astype(int) - frames[-1].image.astype(int)).max() <= 1
    finally:
        maker.release()


def test_adaptive_quality_ends_at_adaptive_regions_that_the_scene_reproduces(viewer):
    maker = FrameMaker(viewer.mesh)
    try:
        request = replace(viewer.request, quality="adaptive", max_triangles=150_000)
        frames = _refine_to_still(maker, request, max_planes=6)
        last = frames[-1]
        assert last.bounds is not None and len(last.bounds) == last.ladder.n + 1
        assert np.ptp(np.diff(last.bounds)) > 0           # not uniform
        scene = scene_for(viewer.base_scene, request, last.ladder, bounds=last.bounds)
        assert scene.regions is None and len(scene.bounds) == last.ladder.n + 1
        ref = to_uint8(slicer.render(scene, renderer="gl").image)
        assert np.abs(ref.astype(int) - last.image.astype(int)).max() <= 1
    finally:
        maker.release()


def test_clip_and_subsample_select_planes_as_slicing_does(viewer):
    mesh, view = viewer.mesh, viewer.request.view
    full = slicer.slice_mesh(mesh, view, 40)
    near, far = np.quantile(full.plane_depths, [0.2, 0.7])
    want = slicer.slice_mesh(mesh, view, 40, clip=(near, far))
    got = clip_stack(full, (near, far))
    assert np.array_equal(got.plane_depths, want.plane_depths)
    assert np.array_equal(got.plane_spacing, want.plane_spacing)
    assert np.array_equal(got.triangles, want.triangles)
    np.testing.assert_array_equal(got.vertices, want.vertices)
    from slicer.viewer.ladder import Ladder
    lad = Ladder.plan(*slicer.planes.spacing.depth_range(mesh, view), 40, 40)
    sub = subsample(full, 4, lad)
    assert sub.n_planes == 10
    np.testing.assert_allclose(sub.plane_spacing.sum(), lad.z_max - lad.z_min)
    np.testing.assert_allclose(sub.plane_spacing, voronoi_spacing(sub.plane_depths,
                                                                  lad.z_min, lad.z_max))
    # a stride keeps every plane's slice as it was
    assert np.array_equal(sub.plane(1).triangles, full.plane(4).triangles)


@pytest.mark.parametrize("first", [1, 16])
def test_the_triangle_cap_caps_the_still(viewer, first):
    maker = FrameMaker(viewer.mesh)
    try:
        request = replace(viewer.request, quality="nyquist", max_triangles=400_000)
        frames = _refine_to_still(maker, request, max_planes=first)
        # planned with the first frame's planes, planned again on denser ones
        assert 0.8 * 400_000 <= frames[-1].result.triangles <= 1.15 * 400_000
        assert frames[-1].ladder.n < slicer.nyquist_count(viewer.mesh, request.view)
        assert frames[-1].result.planes == frames[-1].ladder.n
    finally:
        maker.release()


def test_an_edit_draws_exactly_a_coarser_ladder_level(viewer):
    maker = FrameMaker(viewer.mesh)
    try:
        request = replace(viewer.request, quality=301)
        frames = _refine_to_still(maker, request, max_planes=9)
        lad = frames[-1].ladder
        for level in (1, 3, lad.top):
            sub = maker._level_of_stack(level)
            np.testing.assert_allclose(sub.plane_depths, lad.depths(lad.indices(level)),
                                       rtol=0, atol=1e-12)
            direct = slicer.slice_mesh(viewer.mesh, request.view, lad.regions(level))
            assert sub.n_triangles == direct.n_triangles
        frame = maker.run(Job(50, "redraw", 1, 1, "interactive", level=3), request,
                          lambda j: True)
        assert frame.result.planes == lad.count(3) and frame.result.sliced == 0
    finally:
        maker.release()


def test_a_stale_job_is_cancelled_before_any_work(viewer):
    maker = FrameMaker(viewer.mesh)
    with pytest.raises(Cancelled):
        maker.run(Job(1, "refine", 1, 0, "refining", level=0), viewer.request, lambda j: False)
    with pytest.raises(Cancelled):   # no slices of this view yet
        maker.run(Job(1, "refine", 1, 0, "refining", level=0), viewer.request, lambda j: True)
    maker.release()


def test_the_gl_thread_renders_in_its_own_context_and_releases_everything(viewer):
    from slicer.renderers import gl
    before = gl.live_objects()
    maker = FrameMaker(viewer.mesh)
    thread = GLThread()
    job = Job(1, "view", 1, 0, "interactive", max_planes=4)
    frame = thread.submit(maker.run, job, viewer.request, lambda j: True).result(60)
    assert frame.image.shape == (SIZE[1], SIZE[0], 3) and frame.image.any()
    assert maker.renderer.ctx is not gl.get_context()      # not the main thread's
    assert gl.live_objects() > before
    thread.stop(maker.release)
    assert not thread.alive
    assert gl.live_objects() == before


def test_a_fixed_level_decimates_a_views_target_once_and_never_its_coarse_frames(viewer):
    maker = FrameMaker(viewer.mesh)
    try:
        request = replace(viewer.request, quality=65, lod=0.5)
        frames = _refine_to_still(maker, request, max_planes=5)
        assert frames[0].ladder.top > 0
        coarse = [f for f in frames if f.result.level > 0]
        assert coarse and all(f.result.lod is None and "decimate" not in f.result.seconds
                              for f in coarse)
        still = frames[-1].result
        assert still.level == 0 and still.lod == 0.5
        decimated = [f for f in frames if "decimate" in f.result.seconds]
        assert len(decimated) == 1
        full = slicer.slice_mesh(viewer.mesh, request.view, frames[-1].ladder.regions(0))
        assert 0.3 * full.n_triangles < still.triangles < 0.7 * full.n_triangles
        # an edit redraws the level made (no second decimation)
        again = maker.run(Job(60, "redraw", 1, 1, "interactive", level=0), request,
                          lambda j: True)
        assert again.result.lod == 0.5 and again.result.triangles == still.triangles
        assert "decimate" not in again.result.seconds
        # a new view: its coarse first frame is drawn as sliced
        moved = replace(request, view=request.view.azimuth(20.0))
        first = maker.run(Job(61, "view", 2, 1, "interactive", max_planes=5), moved,
                          lambda j: True)
        assert first.result.lod is None and "decimate" not in first.result.seconds
    finally:
        maker.release()


def test_a_delta_e_target_ends_at_the_planes_predicted_for_it(viewer):
    nyquist = slicer.nyquist_count(viewer.mesh, viewer.request.view)
    got = {}
    for target in (0.4, 2.0):
        maker = FrameMaker(viewer.mesh)
        try:
            request = replace(viewer.request, quality="delta_e", delta_e=target)
            frames = _refine_to_still(maker, request, max_planes=9)
            for _ in range(4):       # a re-plan at the still refines its new ladder
                still = maker.run(Job(80, "still", 1, 0, "still", "png"), request,
                                  lambda j: True)
                if not still.result.replanned:
                    break
                frames = [still] + _refine_rest(maker, request)
            n = still.ladder.n
            de = maker.de_still()
            assert de is not None and still.result.planes == n <= nyquist
            assert de <= 1.1 * target or n == nyquist
            scene = scene_for(viewer.base_scene, request, still.ladder)
            assert scene.regions == n        # scene.toml reproduces the still
            got[target] = n
        finally:
            maker.release()
    assert got[2.0] < got[0.4]


def _refine_rest(maker, request):
    out = []
    while maker.level > 0:
        level = maker.level - 1
        out.append(maker.run(Job(100 + len(out), "refine", 1, 0,
                                 "still" if level == 0 else "refining",
                                 "png" if level == 0 else "jpeg", level=level),
                             request, lambda j: True))
    return out


@pytest.mark.parametrize("mode", ["maximum", "additive"])
def test_a_blending_still_is_slicer_render_of_its_scene(viewer, mode):
    """The drawer's blending control: the still in a blending mode is what
    ``slicer render`` of its scene (``[transfer] blending``) draws."""
    from slicer.viewer.controls import make_request
    v = viewer
    c = dict(v.controls, blending=mode)
    request = make_request(c, mesh=v.mesh, base_tf=v.request.tf, tfs={}, view=v.request.view,
                           max_triangles=v.request.max_triangles,
                           opacity_model=v.request.opacity_model, size=v.request.size)
    assert request.blending == mode
    maker = FrameMaker(v.mesh)
    try:
        frames = _refine_to_still(maker, replace(request, quality=24))
        scene = scene_for(v.base_scene, replace(request, quality=24), frames[-1].ladder)
        assert scene.blending == mode and slicer.Scene.from_dict(scene.to_dict()).blending == mode
        want = to_uint8(slicer.render(scene, renderer="gl").image)
        diff = np.abs(frames[-1].image.astype(int) - want.astype(int))
        assert diff.max() <= 1 and np.count_nonzero(diff) <= 1e-3 * diff.size
        composite = to_uint8(slicer.render(scene, renderer="gl", blending="composite").image)
        assert np.abs(composite.astype(int) - want.astype(int)).max() > 10
    finally:
        maker.release()


@pytest.mark.parametrize("bad", ["maximun", "", None, 3])
def test_a_bad_blending_control_is_refused(viewer, bad):
    from slicer.errors import ViewerError
    from slicer.viewer.controls import make_request
    v = viewer
    with pytest.raises(ViewerError, match="blending must be one of composite, maximum"):
        make_request(dict(v.controls, blending=bad), mesh=v.mesh, base_tf=v.request.tf,
                     tfs={}, view=v.request.view, max_triangles=v.request.max_triangles,
                     opacity_model=v.request.opacity_model, size=v.request.size)


@pytest.mark.parametrize("bricks", [0, 48])
def test_the_viewer_slices_with_the_scenes_bricks(tmp_path, bricks):
    """``[slicing] bricks`` of the scene reaches every frame's slicing (the frame
    resolved from it, as ``slicer render`` slices): the record says so, the slices
    are the flat ones, and the viewer's scene keeps the key."""
    p = tmp_path / "s.toml"
    p.write_text('[mesh]\nsource = "default"\n[slicing]\nregions = 7\n'
                 f'bricks = {bricks}\n[image]\nsize = [64, 64]\n')
    v = open_viewer(str(p))
    assert v.base_scene.bricks == bricks and v.maker.bricks == bricks
    try:
        frame = v.maker.run(Job(1, "view", 1, 0, "interactive", max_planes=3), v.request,
                            lambda j: True)
        stack = v.maker.stack
        info = stack.meta["bricks"]
        assert info["tets_per_brick"] == bricks
        if bricks:
            assert info["count"] == v.mesh.bricks(bricks).count
            assert info["tets_examined"] < v.mesh.n_tets
        flat = slicer.slicing.slice_mesh(v.mesh, v.request.view,
                                         frame.ladder.regions(v.maker.level), bricks=0)
        assert np.array_equal(stack.triangles, flat.triangles)
        assert np.array_equal(stack.vertices, flat.vertices)
        assert v.scene.bricks == bricks
    finally:
        v.maker.release()
