"""A small time series on disk for the tests: one .vtu per step (written by
pyvista) and a .pvd collection, with optional defects per step."""

import numpy as np

from _meshes import box_mesh
from slicer.io import to_pyvista

MESH = box_mesh((3, 2, 2))
TIMES = (0.0, 0.5, 1.25, 2.0)


def field_at(points, k):
    """The test series' field at step k (distinct at every step and point)."""
    return np.sin(points[:, 0] * (k + 1)) + 0.1 * k * points[:, 1]


def write_vtu_steps(tmp_path, mesh=MESH, times=TIMES, move=(), drop_field=(), other_mesh=(),
                    nan=()):
    """One .vtu per step, written by pyvista; returns (time, file name) entries."""
    entries = []
    for k, t in enumerate(times):
        m = box_mesh((4, 2, 2)) if k in other_mesh else mesh
        g = to_pyvista(m, "s")
        g.point_data["p"] = field_at(m.points, k)
        g.point_data["u"] = np.c_[m.points[:, :2] * k, np.ones(m.n_points)]
        if k in move:
            g.points = g.points * 1.5 + 0.25
        if k in drop_field:
            del g.point_data["p"]
        if k in nan:
            p = np.array(g.point_data["p"])
            p[3] = np.nan
            g.point_data["p"] = p
        name = f"step_{k}.vtu"
        g.save(str(tmp_path / name))
        entries.append((t, name))
    return entries


def write_pvd(path, entries):
    import xml.etree.ElementTree as ET
    root = ET.Element("VTKFile", type="Collection", version="0.1")
    col = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(col, "DataSet", timestep=repr(float(t)), part="0", file=name)
    ET.ElementTree(root).write(path, xml_declaration=True)
    return path


def pvd_series(tmp_path, **kw):
    return write_pvd(tmp_path / "run.pvd", write_vtu_steps(tmp_path, **kw))
