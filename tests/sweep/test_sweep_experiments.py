"""The experiments' grids through the sweep runner: the same results on Dask
workers as in this process (their default)."""

from experiments import datasets_table, nyquist_study
from slicer.sweep.runner import Task, run_tasks


def test_nyquist_render_item_on_a_worker(cluster):
    """A render of the Nyquist study's grid on a worker, which loads the quick mesh
    by name: the same row (times aside) and image as in this process."""
    import numpy as np

    from slicer.renderers.reference import render_reference
    from slicer.sweep.runner import Dep
    _, client = cluster
    import slicer
    args = nyquist_study.parse_args(["--quick"])
    name, mesh, view, tf, _ = nyquist_study._configs(args)[0][0]
    size = (24, 24)
    # a count, and regions as an object (an adaptive plan's are ZRegions)
    items = [{"regions": 8}, {"regions": slicer.make_regions(mesh, view, regions=12)}]
    ref = render_reference(mesh, view, tf, size)
    here = [nyquist_study.render_item(mesh, view, tf, it, size, "gl", ref.image)
            for it in items]
    tasks = [Task("ref", None, (ref.image,))]
    tasks += [Task(f"r{i}", nyquist_study.render_item,
                   (name, view, tf, it, size, "gl", Dep("ref"))) for i, it in enumerate(items)]
    out = run_tasks(tasks, client=client, progress=False)
    for i, (row, image, c) in enumerate(here):
        assert out[f"r{i}"].ok, out[f"r{i}"].error
        row2, image2, c2 = out[f"r{i}"].value
        drop = {k: v for k, v in row.items() if not k.startswith("seconds")}
        assert drop == {k: v for k, v in row2.items() if not k.startswith("seconds")}
        assert np.array_equal(image, image2) and c.delta_e_mean == c2.delta_e_mean


def test_datasets_table_image_task(cluster, tmp_path):
    """``datasets_table.render`` on a worker returns what it returns here: the same
    JSON (times aside) and the same PNG bytes, written by the caller."""
    _, client = cluster
    out = datasets_table.ROOT / "docs" / "img" / "datasets_default.png"   # not written
    before = out.stat().st_mtime_ns if out.exists() else None
    here = datasets_table.render("default", out, None, "24x24")
    there = run_tasks([Task("image", datasets_table.render, ("default", out, None, "24x24"))],
                      client=client, progress=False)["image"]
    assert there.ok, there.error
    (d1, png1), (d2, png2) = here, there.value
    assert png1 == png2 and png1.startswith(b"\x89PNG")
    assert d1["out"] == d2["out"] == str(out) and d1["n_triangles"] == d2["n_triangles"]
    assert d1["command"] == "slicer render default --out docs/img/datasets_default.png " \
                           "--size 24x24"
    assert (out.stat().st_mtime_ns if out.exists() else None) == before
