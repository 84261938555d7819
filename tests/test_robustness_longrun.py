"""Long runs: 1,000 renders in one process without growth in GL objects, GL
buffer memory, host memory or contexts.

llvmpipe has no GPU-memory query (GL_NVX_gpu_memory_info / GL_ATI_meminfo), so
GPU memory is measured by what it consists of: every moderngl object created
during the run is recorded (the context's factory methods are wrapped) and, at
the end, the ones never released must be exactly those the live renderers
hold, and the bytes of the live buffers must be bounded by the largest stack
uploaded. Host memory is the resident size (psutil), sampled after a warm-up.
"""

import gc
import warnings

import numpy as np
import psutil
import pytest

FRAMES = 1000
WARMUP = 200
#: Resident-memory growth allowed between the end of the warm-up and the last
#: frame: room for allocator noise; a leaked stack upload (>= 100 kB a frame
#: here) would add > 80 MB over the 800 measured frames.
RSS_GROWTH_BYTES = 40_000_000

FACTORIES = ("buffer", "texture", "texture_array", "texture3d", "texture_cube",
             "depth_texture", "renderbuffer", "depth_renderbuffer", "framebuffer",
             "vertex_array", "simple_vertex_array", "program", "compute_shader", "query",
             "sampler", "scope")


@pytest.fixture
def tracked(monkeypatch, gl_context):
    """Every moderngl object created from now on (strong references: an object
    dropped without release() stays countable)."""
    import moderngl

    made = []
    for name in FACTORIES:
        real = getattr(moderngl.Context, name, None)
        if real is None:
            continue

        def wrapper(self, *a, _real=real, **k):
            obj = _real(self, *a, **k)
            made.append(obj)
            return obj
        monkeypatch.setattr(moderngl.Context, name, wrapper)
    return made


def _unreleased(objs):
    import moderngl
    return [o for o in objs if not isinstance(getattr(o, "mglo", None), moderngl.InvalidObject)]


def _buffer_bytes(renderers):
    """Bytes of the vertex and index buffers the renderers hold."""
    return sum(b.size for r in renderers for b in (r.vbo, r.ibo) if b is not None)


def _held_by(renderer):
    names = ("prog", "lut_texture", "vbo", "ibo", "vao", "fbo", "_color")
    held = [getattr(renderer, n, None) for n in names]
    held += [v for k, v in vars(renderer).items() if k not in names and hasattr(v, "mglo")]
    return {id(o) for o in held if o is not None}


@pytest.mark.slow
def test_a_thousand_renders_leak_nothing(tracked):
    import moderngl

    import slicer
    from lod import apply_lod
    from slicer.io.default_mesh import default_mesh
    from slicer.renderers import gl as R
    from slicer.slicing import slice_mesh
    from slicer.colour.transfer import default_transfer
    from slicer.model.view import View

    meshes = [default_mesh(8, 16, 6), default_mesh(6, 12, 4)]
    tfs = [default_transfer(m) for m in meshes]
    ctx = R.get_context()
    before = _buffer_bytes(r for r in R._SHARED.values() if not r._released)
    proc = psutil.Process()
    rss, largest_upload, lod_frames = {}, 0, 0
    sizes = ((32, 32), (24, 40))
    for i in range(FRAMES):
        k = i % 2 if i % 7 else 1 - i % 2
        mesh, tf = meshes[k], tfs[k]
        view = View.default(mesh, azimuth=(37 * i) % 360, elevation=(13 * i) % 120 - 60)
        regions = 1 + (7 * i) % 64
        size = sizes[(i // 50) % 2]
        if i % 10 == 5:  # a renderer of its own, released by the with-block
            with R.Renderer(size) as r:
                res = r.render(mesh, view, tf, regions)
        elif i % 25 == 3:
            stack = slice_mesh(mesh, view, min(regions, 6))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                coarse = apply_lod(stack, ("high", "low")[(i // 25) % 2])
            res = R.shared_renderer(size).render_stack(coarse, view, tf)
            lod_frames += 1
        else:
            res = slicer.render(mesh, view, tf, regions=regions, size=size, renderer="gl")
        # vertex buffer <= 3 vertices x 16 bytes per triangle, index buffer 12 bytes
        largest_upload = max(largest_upload, (3 * 16 + 12) * res.n_triangles)
        assert res.rgba.shape == (size[1], size[0], 4)
        if i % 100 == 0:
            assert res.alpha.max() > 0  # the frames are real images
        if i + 1 in (WARMUP, FRAMES) or (i + 1) % 100 == 0:
            gc.collect()
            rss[i + 1] = proc.memory_info().rss
    gc.collect()

    # --- no context leaked, no GL error left behind, the shared context kept
    # (a context another GL user invalidated earlier in the process is released
    # when it is replaced: only live ones count)
    contexts = [o for o in gc.get_objects() if isinstance(o, moderngl.Context)
                and not isinstance(o.mglo, moderngl.mgl.InvalidObject)]
    assert len(contexts) == 1 and R.get_context() is ctx
    assert ctx.error == "GL_NO_ERROR"

    # --- GL objects: the unreleased ones are exactly those the shared renderer holds
    shared = [r for r in R._SHARED.values() if not r._released]
    held = set().union(*(_held_by(r) for r in shared)) if shared else set()
    live = _unreleased(tracked)
    assert len(tracked) > 100  # the fresh renderers and regrowths were seen
    assert {id(o) for o in live} <= held, [type(o).__name__ for o in live if id(o) not in held]
    assert len(live) <= 7 * len(shared)

    # --- GL buffer memory: bounded by the largest upload (geometric growth 5/4), or
    # by what the shared renderer held before the run (earlier, larger stacks)
    buffer_bytes = _buffer_bytes(shared)
    assert 0 < buffer_bytes <= max(before, 1.25 * largest_upload + 4096)

    # --- host memory: flat after the warm-up
    growth = rss[FRAMES] - rss[WARMUP]
    steps = np.diff([rss[k] for k in sorted(rss) if k >= WARMUP])
    assert growth < RSS_GROWTH_BYTES, f"RSS grew {growth / 1e6:.1f} MB: {rss}"
    assert lod_frames == FRAMES // 25  # i = 3, 28, 53, ...: every 25th frame decimated
    print(f"\n{FRAMES} frames ({lod_frames} with LoD): {len(tracked)} GL objects made, "
          f"{len(live)} live ({buffer_bytes:,} buffer bytes); RSS {rss[WARMUP] / 1e6:.1f} -> "
          f"{rss[FRAMES] / 1e6:.1f} MB (steps of 100 frames, MB: "
          f"{', '.join(f'{s / 1e6:+.1f}' for s in steps)})")


def test_released_renderers_free_every_object(tracked):
    """The accounting above can fail: a renderer that is dropped without
    release() leaves its objects unreleased, and they are seen."""
    from slicer.renderers.gl import Renderer
    r = Renderer((8, 8))
    made = _unreleased(tracked)  # (the liveness probe's 4-byte buffer is released)
    assert len(made) >= 4
    del r
    gc.collect()
    assert len(_unreleased(tracked)) == len(made)  # dropping does not release (gc_mode None)
    for o in _unreleased(tracked):
        o.release()
    with Renderer((8, 8)):
        pass
    assert _unreleased(tracked) == []
