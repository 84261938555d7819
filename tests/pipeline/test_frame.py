"""The one resolver: every entry point gives the same Frame for the same scene.

slicer.render's resolution (:func:`slicer.resolve`), the CLI's argument parsing
(``slicer render``), the viewer's first scene, a sweep task's layout, a
distributed frame (``--workers 0``) and :class:`StepRenderer` all resolve their
scene through :func:`slicer.pipeline.frame.resolve`; here a scene is drawn at random and
every entry point's Frame is compared (:meth:`Frame.key`).
"""

import argparse
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import slicer
from slicer.cli import render as cli_render
from slicer.errors import RenderError
from slicer.pipeline.frame import ALIASES, render_frame, resolve
from slicer.renderers.protocol import GLRenderer, SoftwareRenderer, drawer

SCENES = st.fixed_dictionaries({
    "azimuth": st.sampled_from([None, 0.0, 30.0, -75.5]),
    "elevation": st.sampled_from([None, 0.0, 20.0]),
    "regions": st.sampled_from([None, 4, 9, "nyquist"]),
    "cmap": st.sampled_from([None, "magma", "coolwarm"]),
    "clim": st.sampled_from([None, (0.0, 1.0), (-0.5, 2.0)]),
    "size": st.sampled_from([None, (16, 12), (24, 24)]),
    "renderer": st.sampled_from(["gl", "software"]),
    "blending": st.sampled_from([None, "maximum", "average"]),
    "shade": st.sampled_from([None, True]),
}).filter(lambda s: not (s["shade"] and s["blending"]))


def cli_args(argv):
    p = argparse.ArgumentParser()
    sub = p.add_subparsers()
    cli_render.register(sub)
    return p.parse_args(["render", *argv])


def argv_of(scene):
    argv = ["default", "--renderer", scene["renderer"]]
    for k in ("azimuth", "elevation"):
        if scene[k] is not None:
            argv += [f"--{k}", str(scene[k])]
    if scene["regions"] == "nyquist":
        argv += ["--nyquist"]
    elif scene["regions"] is not None:
        argv += ["--regions", str(scene["regions"])]
    if scene["cmap"] is not None:
        argv += ["--cmap", scene["cmap"]]
    if scene["clim"] is not None:
        argv += ["--clim", *map(str, scene["clim"])]
    if scene["size"] is not None:
        argv += ["--size", "{}x{}".format(*scene["size"])]
    if scene["blending"] is not None:
        argv += ["--blending", scene["blending"]]
    if scene["shade"]:
        argv += ["--shade"]
    return argv


def front_door(scene, **more):
    """slicer.render's resolution: its own keywords, pyvista's names for the rest."""
    kw = {k: v for k, v in scene.items() if v is not None}
    over = {k: kw.pop(k) for k in ("azimuth", "elevation") if k in kw}
    return resolve("default", **over, **kw, **more)


def key(frame, drop=()):
    k = frame.key()
    for d in drop:
        k.pop(d)
    return k


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=SCENES)
def test_every_entry_point_gives_the_same_frame(scene, default_mesh):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ours = front_door(scene)
        args = cli_args(argv_of(scene))
        cli = cli_render.resolve_args(args, renderer=args.renderer)
        assert key(cli) == key(ours)
        # a sweep task: the scene layout the CLI resolved, written and read back
        from slicer.sweep.tasks import task_frame
        spec = {"scene": cli.scene.to_dict(), "renderer": scene["renderer"]}
        assert key(task_frame(spec)) == key(ours)
        # the viewer: the same scene entries (it takes no cmap or clim)
        from slicer.viewer import viewer_frame
        plain = dict(scene, cmap=None, clim=None, blending=None, shade=None)
        v = viewer_frame("default", **{k: v for k, v in plain.items()
                                       if v is not None and k != "renderer"})
        assert key(v, drop=("renderer",)) == key(front_door(plain), drop=("renderer",))
        # a distributed frame: the same, on workers
        d = cli_render.resolve_args(cli_args(argv_of(scene) + ["--workers", "0"]),
                                    renderer=args.renderer, workers=0)
        assert key(d, drop=("distributed",)) == key(ours, drop=("distributed",))
        assert d.execution.distributed and not ours.execution.distributed
    # what the frame says is what is drawn: the size, the planes, the view's depth order
    assert ours.image.size == (scene["size"] or (512, 512)) or scene["size"] is None
    if scene["regions"] not in (None, "nyquist"):
        assert len(ours.regions) == scene["regions"]
    if scene["clim"] is not None:
        assert ours.tf.range == scene["clim"]
    assert ours.image.blending == (scene["blending"] or "composite")
    assert (ours.image.lighting is not None) == bool(scene["shade"])


def test_the_other_spellings_map_to_one():
    """pyvista's names and the duplicate spellings give the same Frame as ours."""
    a = resolve("default", size=(20, 10), field=None, regions="nyquist", memory_budget="1GB")
    b = resolve("default", window_size=(20, 10), nyquist=True, budget="1GB")
    assert key(a) == key(b)
    assert ALIASES["time"] == "time_value" and ALIASES["budget"] == "memory_budget"
    with pytest.raises(slicer.SlicerError, match="window_size and size"):
        resolve("default", size=(20, 10), window_size=(10, 10))
    with pytest.raises(RenderError, match="budget and memory_budget"):
        resolve("default", memory_budget="1GB", budget="2GB")
    with pytest.raises(RenderError, match="nyquist=True and regions"):
        resolve("default", regions=8, nyquist=True)


def test_a_frame_is_frozen_and_typed():
    f = resolve("default", regions=6, size=(16, 16))
    with pytest.raises(AttributeError):
        f.view = None
    assert f.execution.renderer == "auto" and f.method == "zregion"
    assert len(f.regions) == 6 and f.image.size == (16, 16)
    assert f.replace(image=f.image).key() == f.key()


def test_step_renderer_from_a_frame_draws_the_frame(tmp_path):
    """StepRenderer.from_frame(frame) draws step k as render_frame draws the frame
    of that step (the same view, TF, planes and image)."""
    from _series import pvd_series
    path = pvd_series(tmp_path)
    f = resolve(str(path), regions=5, size=(20, 16), renderer="software", time_index=2)
    sr = slicer.StepRenderer.from_frame(f)
    assert sr.view is f.view and sr.size == (20, 16) and sr.field == f.mesh.field_name(f.field)
    step = sr.render(2)
    direct = render_frame(f)
    np.testing.assert_allclose(step.rgba, direct.rgba, rtol=0, atol=1e-12)
    assert step.n_planes == direct.n_planes == 5


def test_one_factory_and_no_none_for_software():
    assert isinstance(drawer("software", (8, 8)), SoftwareRenderer)
    with pytest.raises(RenderError, match="renderer must be one of auto, gl, software"):
        drawer("vulkan")
    d = drawer("auto", (8, 8))
    assert isinstance(d, (GLRenderer, SoftwareRenderer))
    assert drawer(d, (8, 8)) is d
