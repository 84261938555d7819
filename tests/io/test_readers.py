"""The .off and PLOT3D readers: round trips, independent references, the
paper's counts on the real files, and every malformed input -> MeshError."""

import os
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from slicer.errors import FieldError, MeshError
from slicer.io import load_mesh, reader_for
from slicer.io.off import read_off, write_off
from slicer.io.plot3d import (PLOT3D_SCALARS, hex_tets, plot3d_layout, q_path_for, read_plot3d,
                              read_plot3d_arrays, weld_grid_seams, write_plot3d)

DATA = Path(os.environ.get("SLICER_DATA", "")) if os.environ.get("SLICER_DATA") else None
GAMMA = 1.4


def _need(*rel):
    if DATA is None or not all((DATA / r).is_file() for r in rel):
        pytest.skip(f"data directory absent (SLICER_DATA={os.environ.get('SLICER_DATA')!r}) "
                    f"or lacks {', '.join(rel)}")
    return [DATA / r for r in rel]


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **kw)


def faces_count(tets):
    """Occurrences of each triangle (by sorted vertex ids) among the tets' faces."""
    f = np.concatenate([tets[:, [0, 1, 2]], tets[:, [0, 1, 3]], tets[:, [0, 2, 3]],
                        tets[:, [1, 2, 3]]])
    _, counts = np.unique(np.sort(f, axis=1), axis=0, return_counts=True)
    return counts


# =================================================================== .off
def _grid_tets(n):
    from slicer.io.structured import structured_tets
    return structured_tets((n, n, n))


def _grid_points(n, seed, jitter=0.2):
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n, dtype=float)] * 3, indexing="ij"), -1)
    pts = np.stack([g[..., 0].ravel("F"), g[..., 1].ravel("F"), g[..., 2].ravel("F")], 1)
    return pts + rng.uniform(-jitter, jitter, pts.shape)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(n=st.integers(2, 4), seed=st.integers(0, 10_000), scale=st.sampled_from([1e-3, 1.0, 1e4]))
def test_off_round_trip(tmp_path, n, seed, scale):
    pts = _grid_points(n, seed) * scale
    tets = _grid_tets(n)
    s = np.random.default_rng(seed).normal(size=len(pts))
    path = tmp_path / f"m{n}_{seed}.off"
    write_off(path, pts, tets, s)
    m = read_off(path)
    assert m.n_points == len(pts) and m.n_tets == len(tets) and m.n_degenerate == 0
    np.testing.assert_array_equal(m.points, pts)  # %.17g is exact
    np.testing.assert_array_equal(m.fields["scalars"], s)
    # same tets up to the orientation fix (a swap of the last two vertices)
    np.testing.assert_array_equal(np.sort(m.tets, axis=1), np.sort(tets, axis=1))
    assert np.all(m.volumes > 0)


def test_off_ignores_blank_and_comment_lines(tmp_path):
    p = tmp_path / "t.off"
    p.write_text("# a comment\n4 1\n\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n\n0 1 2 3\n")
    m = read_off(p)
    assert m.n_tets == 1 and m.volume == pytest.approx(1 / 6)
    assert m.field_range() == (1.0, 4.0)


def test_off_warns_on_unused_vertices(tmp_path):
    p = tmp_path / "t.off"
    p.write_text("5 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n9 9 9 9\n0 1 2 3\n")
    with pytest.warns(UserWarning, match="1 of 5 vertices are not used"):
        m = read_off(p)
    assert m.bounds[0, 1] == 1.0  # bounds only over used points


_GOOD = "4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 3\n"


@pytest.mark.parametrize("text, match", [
    ("", "empty"),
    ("\n# only a comment\n", "empty"),
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n", "truncated"),                     # no tets
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n", "truncated"),            # cut at the end
    ("4 2\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 3\n", "truncated"),   # wrong count
    ("3 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 3\n", "extra lines"),  # wrong count
    ("3 2\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0.5 0 1 4\n0 1 2 3\n", "line 5"),   # vertex as tet
    (_GOOD + "0 1 2 3\n", "extra lines"),
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 4\n", "outside"),     # index == nverts
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 -1\n", "outside"),
    ("4 1\n0 0 0 1\n1 0 0 abc\n0 1 0 3\n0 0 1 4\n0 1 2 3\n", "line 3"),   # text in a vertex
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 two 3\n", "line 6"),   # text in a tet
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 3.5\n", "line 6"),   # float index
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 99999999999999999999\n", "line 6"),
    ("4 1\n0 0 0\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 3\n", "line 2"),       # 3 columns
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2\n", "line 6"),
    ("4 1 7\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 3\n", "header"),
    ("four one\n", "header"),
    ("4.0 1\n", "header"),
    ("0 0\n", "at least 1"),
    ("-4 1\n", "at least 1"),
    ("1000000000000000000 1000000000000000000\n0 0 0 0\n", "truncated"),   # no allocation
    ("OFF\n4 4 6\n0 0 0\n", "Geomview"),
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\nnan 0 1 4\n0 1 2 3\n", "NaN"),
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 inf\n0 1 2 3\n", "NaN"),
    ("4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 2\n", "repeat"),
    ("4 1\n0 0 0 1\n1 0 0 2\n2 0 0 3\n3 0 0 4\n0 1 2 3\n", "degenerate"),  # flat: all dropped
])
def test_off_malformed_raises_mesh_error_naming_the_file(tmp_path, text, match):
    p = tmp_path / "bad.off"
    p.write_text(text)
    with pytest.raises(MeshError, match=match) as exc:
        _quiet(read_off, p)
    assert str(p) in str(exc.value)


def test_off_binary_garbage_and_options(tmp_path):
    p = tmp_path / "bin.off"
    p.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(MeshError, match="not a text") as exc:
        read_off(p)
    assert str(p) in str(exc.value)
    q = tmp_path / "ok.off"
    q.write_text(_GOOD)
    with pytest.raises(MeshError, match="tets_per_hex"):
        read_off(q, tets_per_hex=6)
    with pytest.raises(MeshError, match="no such file"):
        read_off(tmp_path / "missing.off")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_off_mutations_never_crash(tmp_path, data):
    """Random truncations and token replacements: a mesh or a MeshError, nothing else."""
    pts = _grid_points(2, 1)
    path = tmp_path / "src.off"
    write_off(path, pts, _grid_tets(2), np.arange(len(pts), dtype=float))
    text = path.read_text()
    tokens = text.split(" ")
    kind = data.draw(st.sampled_from(["truncate", "replace", "bytes"]))
    if kind == "truncate":
        out = text[:data.draw(st.integers(0, len(text) - 1))]
    elif kind == "replace":
        i = data.draw(st.integers(0, len(tokens) - 1))
        tokens[i] = data.draw(st.sampled_from(["x", "-1", "1e309", "nan", "", "7.5", "3",
                                               "99999", "0x10", "\x00"]))
        out = " ".join(tokens)
    else:
        b = bytearray(text.encode())
        i = data.draw(st.integers(0, len(b) - 1))
        b[i] = data.draw(st.integers(0, 255))
        out = bytes(b)
    bad = tmp_path / "mut.off"
    bad.write_bytes(out if isinstance(out, bytes) else out.encode())
    try:
        m = _quiet(read_off, bad)
    except MeshError as exc:
        assert str(bad) in str(exc)
    else:
        assert m.n_tets >= 1 and np.all(np.isfinite(m.points))


# ---------------------------------------------------------------- Spx
def test_spx_counts_and_field_range():
    (off,) = _need("spx/spx.off")
    m = load_mesh(off)
    assert (m.n_points, m.n_tets, m.n_degenerate) == (2896, 12936, 0)
    assert m.field_range("scalars") == pytest.approx((0.0, 2.254), abs=5e-4)
    # connectivity exactly as in the file (every tet is positively oriented there)
    raw = np.loadtxt(off, skiprows=1 + 2896, dtype=np.int64)
    np.testing.assert_array_equal(m.tets, raw)
    assert m.e_min == pytest.approx(0.056699, rel=1e-5)


def test_spx_off_and_vtk_give_the_same_mesh():
    off, vtk = _need("spx/spx.off", "spx/spx.vtk")
    a, b = load_mesh(off), load_mesh(vtk)
    np.testing.assert_array_equal(a.tets, b.tets)
    assert list(a.fields) == list(b.fields) == ["scalars"]
    # spx.vtk stores float32: the .off values rounded to float32 are exactly its values
    np.testing.assert_array_equal(a.points.astype(np.float32), b.points.astype(np.float32))
    np.testing.assert_array_equal(a.fields["scalars"].astype(np.float32), b.fields["scalars"])
    assert np.abs(a.points - b.points).max() < 2.5e-7


def test_loading_is_cached():
    (off,) = _need("spx/spx.off")
    assert load_mesh(off) is load_mesh(str(off))


# ================================================================= PLOT3D
def _rectilinear(dims, seed):
    """Axis-aligned grid with random spacings, i fastest, and a smooth Q."""
    rng = np.random.default_rng(seed)
    axes = [np.cumsum(np.r_[0.0, rng.uniform(0.5, 2.0, d - 1)]) for d in dims]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    xyz = np.stack([X.ravel("F"), Y.ravel("F"), Z.ravel("F")], 1)
    rho = 1.0 + 0.5 * np.sin(xyz[:, 0]) + 0.1 * xyz[:, 2]
    mom = np.stack([np.cos(xyz[:, 1]), 0.3 * xyz[:, 0], np.full(len(xyz), 0.2)], 1)
    e0 = 2.5 + 0.5 * np.cos(xyz[:, 2]) + 0.5 * (mom ** 2).sum(1) / rho
    box = np.prod([a[-1] - a[0] for a in axes])
    return xyz, np.column_stack([rho, mom, e0]), box


def _write(tmp_path, dims, xyz, q, name="g", **kw):
    gx, gq = tmp_path / f"{name}xyz.bin", tmp_path / f"{name}q.bin"
    write_plot3d(gx, gq, dims, xyz, q, (0.5, 0.0, 1e5, 0.0), **kw)
    return gx, gq


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(dims=st.tuples(st.integers(2, 5), st.integers(2, 5), st.integers(2, 5)),
       seed=st.integers(0, 1000), tph=st.sampled_from([5, 6]))
def test_plot3d_rectilinear_grid(tmp_path, dims, seed, tph):
    xyz, q, box = _rectilinear(dims, seed)
    gx, _ = _write(tmp_path, dims, xyz, q, name=f"r{seed}_{tph}_{'x'.join(map(str, dims))}")
    m = read_plot3d(gx, tets_per_hex=tph)
    hexes = np.prod(np.array(dims) - 1)
    assert m.n_tets == tph * hexes and m.n_degenerate == 0 and m.n_points == np.prod(dims)
    assert m.volume == pytest.approx(box, rel=1e-5)       # float32 coordinates
    # conforming: interior faces shared by two tets, boundary quads split in two
    counts = faces_count(m.tets)
    ni, nj, nk = dims
    quads = 2 * ((nj - 1) * (nk - 1) + (ni - 1) * (nk - 1) + (ni - 1) * (nj - 1))
    assert set(np.unique(counts)) <= {1, 2}
    assert (counts == 1).sum() == 2 * quads
    # fields against formulas evaluated independently on the float32 values
    f = q.astype(np.float32).astype(np.float64)
    rho, mom, e0 = f[:, 0], f[:, 1:4], f[:, 4]
    np.testing.assert_array_equal(m.fields["Density"], rho)
    np.testing.assert_allclose(m.fields["VelocityMagnitude"],
                               np.linalg.norm(mom, axis=1) / rho, rtol=1e-5)
    p = (GAMMA - 1) * (e0 - 0.5 * (mom ** 2).sum(1) / rho)
    np.testing.assert_allclose(m.fields["Pressure"], p, rtol=1e-5)
    assert list(m.fields) == [n for n in PLOT3D_SCALARS if n in m.fields]


def test_plot3d_numpy_reference_matches_vtk(tmp_path):
    dims = (4, 3, 5)
    xyz, q, _ = _rectilinear(dims, 3)
    gx, gq = _write(tmp_path, dims, xyz, q)
    a = read_plot3d_arrays(gx)
    np.testing.assert_array_equal(a["xyz"], xyz.astype(np.float32))
    np.testing.assert_array_equal(a["q"], q.astype(np.float32))
    np.testing.assert_array_equal(a["properties"], np.float32([0.5, 0.0, 1e5, 0.0]))
    m = read_plot3d(gx, gq)
    np.testing.assert_array_equal(m.points, a["xyz"])


@pytest.mark.parametrize("kw", [dict(byte_order="<"), dict(byte_count=True),
                                dict(precision=8), dict(byte_order="<", byte_count=True,
                                                        precision=8)])
def test_plot3d_layout_variants_give_the_same_mesh(tmp_path, kw):
    dims = (3, 4, 3)
    xyz, q, _ = _rectilinear(dims, 5)
    base = read_plot3d(_write(tmp_path, dims, xyz, q, name="base")[0])
    gx, _ = _write(tmp_path, dims, xyz, q, name="var", **kw)
    lay = plot3d_layout(gx)
    assert (lay.byte_order, lay.byte_count, lay.precision) == (
        kw.get("byte_order", ">"), kw.get("byte_count", False), kw.get("precision", 4))
    m = read_plot3d(gx)
    np.testing.assert_array_equal(m.tets, base.tets)
    tol = 0 if kw.get("precision", 4) == 4 else 1e-6
    np.testing.assert_allclose(m.points, base.points, atol=tol * 10)
    np.testing.assert_allclose(m.fields["Density"], base.fields["Density"], rtol=1e-6)


def test_plot3d_iblank_holes_drop_cells(tmp_path):
    dims = (4, 4, 4)
    xyz, q, _ = _rectilinear(dims, 2)
    ib = np.ones(len(xyz), np.int32)
    ib[len(xyz) - 1] = 0     # corner point (3, 3, 3): one hex touches it
    ib[0] = -1               # negative: an overset interface point, kept
    gx, _ = _write(tmp_path, dims, xyz, q, iblank=ib)
    assert plot3d_layout(gx).iblank
    with pytest.warns(UserWarning, match="IBLANK=0"):
        m = read_plot3d(gx)
    assert m.n_tets == 5 * 27 - np.count_nonzero(
        (hex_tets(dims, 5, xyz) == len(xyz) - 1).any(axis=1))
    assert not m.used_points[len(xyz) - 1] and m.used_points[0]


def _o_grid(ni=4, nj=9, nk=3):
    """An annulus whose j = nj - 1 plane coincides with j = 0 (an O-grid)."""
    r = np.linspace(1.0, 2.0, ni)
    t = np.linspace(0.0, 2 * np.pi, nj)
    t[-1] = 0.0  # exactly the first plane
    z = np.linspace(0.0, 1.0, nk)
    R, T, Z = np.meshgrid(r, t, z, indexing="ij")
    xyz = np.stack([(R * np.cos(T)).ravel("F"), (R * np.sin(T)).ravel("F"), Z.ravel("F")], 1)
    xyz = xyz.astype(np.float32).astype(np.float64)
    q = np.column_stack([1 + xyz[:, 0] ** 2, xyz[:, 1], -xyz[:, 0], np.zeros(len(xyz)),
                         3 + xyz[:, 2]])
    return (ni, nj, nk), xyz, q


def test_plot3d_o_grid_seam_is_welded(tmp_path):
    dims, xyz, q = _o_grid()
    gx, _ = _write(tmp_path, dims, xyz, q)
    ni, nj, nk = dims
    welded = read_plot3d(gx)
    raw = read_plot3d(gx, weld_seams=False)
    assert raw.n_points == ni * nj * nk
    assert welded.n_points == ni * nj * nk - ni * nk
    assert welded.n_tets == raw.n_tets == 5 * (ni - 1) * (nj - 1) * (nk - 1)
    assert welded.volume == pytest.approx(raw.volume)
    # welded: the seam is interior; only the annulus' true boundary remains
    quads = 2 * (nj - 1) * (nk - 1) + 2 * (ni - 1) * (nj - 1)
    assert (faces_count(welded.tets) == 1).sum() == 2 * quads
    assert (faces_count(raw.tets) == 1).sum() == 2 * quads + 4 * (ni - 1) * (nk - 1)


def test_weld_grid_seams_averages_values():
    dims, xyz, _ = _o_grid(3, 5, 2)
    tets = hex_tets(dims, 6)
    v = {"a": np.arange(len(xyz), dtype=float)}
    pts, t2, out = weld_grid_seams(dims, xyz, tets, v)
    ni, nj, nk = dims
    first = [i + ni * (0 + nj * k) for k in range(nk) for i in range(ni)]
    last = [i + ni * ((nj - 1) + nj * k) for k in range(nk) for i in range(ni)]
    assert len(pts) == len(xyz) - len(first)
    new_first = np.searchsorted(np.setdiff1d(np.arange(len(xyz)), last), first)
    np.testing.assert_allclose(out["a"][new_first], 0.5 * (np.array(first) + np.array(last)))
    assert t2.max() == len(pts) - 1


def test_plot3d_field_selection(tmp_path):
    dims = (3, 3, 3)
    xyz, q, _ = _rectilinear(dims, 7)
    gx, _ = _write(tmp_path, dims, xyz, q)
    m = read_plot3d(gx, field="Pressure")
    assert list(m.fields)[0] == "Pressure"
    m2 = read_plot3d(gx, fields=["VelocityMagnitude"])
    assert list(m2.fields) == ["VelocityMagnitude"]
    with pytest.raises(FieldError, match="no PLOT3D field 'Presure'"):
        read_plot3d(gx, field="Presure")
    with pytest.raises(MeshError, match="tets_per_hex"):
        read_plot3d(gx, tets_per_hex=4)
    with pytest.raises(MeshError, match="unknown PLOT3D reader options") as exc:
        load_mesh(gx, tets_per_hexx=6)                     # a typo is not ignored
    assert str(gx) in str(exc.value)
    assert read_plot3d(gx, cache=False) is not read_plot3d(gx, cache=False)


def test_plot3d_nan_fields_left_out_unless_requested(tmp_path):
    """e0 = 0 (as in comb): Entropy & co. are NaN/inf; asking for one is the NaN error."""
    dims = (3, 3, 3)
    xyz, q, _ = _rectilinear(dims, 1)
    q[:, 4] = 0.0
    gx, _ = _write(tmp_path, dims, xyz, q)
    with pytest.warns(UserWarning, match="left out"):
        m = read_plot3d(gx)
    assert "Density" in m.fields and "Entropy" not in m.fields
    with pytest.raises(MeshError, match="NaN or infinite") as exc:
        _quiet(read_plot3d, gx, field="Entropy")
    assert str(gx) in str(exc.value)


def _valid_pair(tmp_path, dims=(3, 4, 2), **kw):
    xyz, q, _ = _rectilinear(dims, 0)
    return _write(tmp_path, dims, xyz, q, **kw)


def test_plot3d_missing_q_names_the_file(tmp_path):
    gx, gq = _valid_pair(tmp_path)
    gq.unlink()
    with pytest.raises(MeshError, match="solution") as exc:
        load_mesh(gx)
    assert str(gq) in str(exc.value)


@pytest.mark.parametrize("damage, match, which", [
    (lambda b: b[:-1], "matches its size", "xyz"),                 # truncated grid
    (lambda b: b[:20], "matches its size", "xyz"),
    (lambda b: b[:6], "only 6 bytes", "xyz"),
    (lambda b: b"", "only 0 bytes", "xyz"),
    (lambda b: b + b"\0", "matches its size", "xyz"),              # trailing bytes
    (lambda b: np.int32([-3, 4, 2]).astype(">i4").tobytes() + b[12:], "matches", "xyz"),
    (lambda b: np.int32([2**30, 2**30, 8]).astype(">i4").tobytes() + b[12:], "matches", "xyz"),
    (lambda b: np.int32([0, 0, 0]).astype(">i4").tobytes() + b[12:], "matches", "xyz"),
    (lambda b: b"\xff" * len(b), "matches", "xyz"),
    (lambda b: b[:-4], "truncated Q", "q"),
    (lambda b: b[:10], "not a PLOT3D solution", "q"),
    (lambda b: np.int32([3, 4, 3]).astype(">i4").tobytes() + b[12:], "grid but", "q"),
    (lambda b: b"", "not a PLOT3D solution", "q"),
])
def test_plot3d_malformed_raises_before_vtk(tmp_path, damage, match, which):
    gx, gq = _valid_pair(tmp_path)
    target = gx if which == "xyz" else gq
    target.write_bytes(damage(target.read_bytes()))
    with pytest.raises(MeshError, match=match) as exc:
        read_plot3d(gx)
    assert str(target) in str(exc.value)


def test_plot3d_flat_grid_and_bad_markers(tmp_path):
    xyz, q, _ = _rectilinear((3, 3, 2), 0)
    flat = xyz[: 9]
    gx, gq = tmp_path / "flatxyz.bin", tmp_path / "flatq.bin"
    write_plot3d(gx, gq, (3, 3, 1), flat, q[:9])
    with pytest.raises(MeshError, match="no 3-D cells"):
        read_plot3d(gx)
    gx, gq = _valid_pair(tmp_path, byte_count=True)
    b = bytearray(gq.read_bytes())
    b[20 + 4 + 16 + 4: 20 + 4 + 16 + 8] = np.int32([7]).astype(">i4").tobytes()
    gq.write_bytes(bytes(b))
    with pytest.raises(MeshError, match="record marker"):
        read_plot3d(gx)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_plot3d_mutations_never_crash(tmp_path, data):
    """Random truncation, header overwrites and byte flips of either file give a
    mesh or a MeshError naming a file; VTK never sees an inconsistent file."""
    gx, gq = _valid_pair(tmp_path)
    target = data.draw(st.sampled_from([gx, gq]))
    b = bytearray(target.read_bytes())
    kind = data.draw(st.sampled_from(["truncate", "header", "flip"]))
    if kind == "truncate":
        b = b[:data.draw(st.integers(0, len(b) - 1))]
    elif kind == "header":
        i = data.draw(st.integers(0, 2))
        b[4 * i:4 * i + 4] = np.int32([data.draw(st.integers(-2**31, 2**31 - 1))]) \
            .astype(">i4").tobytes()
    else:
        i = data.draw(st.integers(0, len(b) - 1))
        b[i] = data.draw(st.integers(0, 255))
    target.write_bytes(bytes(b))
    try:
        m = _quiet(read_plot3d, gx)
    except MeshError as exc:
        assert str(gx) in str(exc) or str(gq) in str(exc)
    else:
        assert m.n_tets >= 1 and np.all(np.isfinite(m.points))


def test_reader_for():
    assert reader_for("a/b.off") is read_off
    assert reader_for("a/bluntfinxyz.bin") is read_plot3d
    assert reader_for("a/grid.xyz") is read_plot3d
    assert reader_for("a/b.vtk") is None and reader_for("a/b.vtu") is None
    assert q_path_for("d/bluntfinxyz.bin") == Path("d/bluntfinq.bin")
    assert q_path_for("d/grid.xyz") == Path("d/grid.q")
    with pytest.raises(MeshError, match="load its grid file bluntfinxyz.bin"):
        reader_for("d/bluntfinq.bin")("d/bluntfinq.bin")


# ------------------------------------------------------ real PLOT3D files
def test_bluntfin_counts_and_degenerate_rule():
    gx, gq = _need("bluntfin/bluntfinxyz.bin", "bluntfin/bluntfinq.bin")
    m = _quiet(load_mesh, gx)
    # n_tets counts kept tets; the 77 zero-volume ones are dropped and counted
    assert (m.n_points, m.n_tets, m.n_degenerate) == (40960, 187318, 77)
    assert m.n_tets + m.n_degenerate == 187395                      # the paper's count
    m6 = _quiet(load_mesh, gx, tets_per_hex=6)
    assert (m6.n_tets + m6.n_degenerate, m6.n_degenerate) == (224874, 115)
    # e_min over the kept cells: finite, the README's 6.7711e-4, same for both splits
    assert m.e_min == pytest.approx(6.7711e-4, rel=1e-4) and m6.e_min == m.e_min
    assert m.edge_lengths.min() > 0
    # the dropped cells are exactly those with two coincident corners
    all5 = hex_tets((40, 32, 32), 5, m.points)
    p = m.points[all5]
    coincident = np.zeros(len(all5), bool)
    for a in range(4):
        for b in range(a + 1, 4):
            coincident |= np.all(p[:, a] == p[:, b], axis=1)
    np.testing.assert_array_equal(np.flatnonzero(coincident), m.dropped_cells)
    _, counts = np.unique(m.points, axis=0, return_counts=True)
    assert (counts == 2).sum() == 39 and counts.max() == 2


def test_bluntfin_vtk_matches_numpy_and_readme_ranges():
    gx, gq = _need("bluntfin/bluntfinxyz.bin", "bluntfin/bluntfinq.bin")
    a = read_plot3d_arrays(gx, gq)
    assert a["layout"].dims == (40, 32, 32) and not a["layout"].iblank
    np.testing.assert_allclose(a["properties"], [2.95, 0.0, 2.1e6, 1.3911], rtol=1e-6)
    m = _quiet(load_mesh, gx)
    np.testing.assert_array_equal(m.points, a["xyz"])
    np.testing.assert_array_equal(m.fields["Density"], a["q"][:, 0])
    rng = {"Density": (0.1926, 4.9775), "StagnationEnergy": (0.769, 25.161),
           "Pressure": (0.2595, 10.0127), "VelocityMagnitude": (0.0, 3.1229),
           "Temperature": (0.599, 2.071)}
    for name, (lo, hi) in rng.items():
        assert m.field_range(name) == pytest.approx((lo, hi), abs=6e-4), name


def test_bluntfin_five_split_is_conforming():
    gx, _ = _need("bluntfin/bluntfinxyz.bin", "bluntfin/bluntfinq.bin")
    a = read_plot3d_arrays(gx)
    tets = hex_tets((40, 32, 32), 5, a["xyz"])
    counts = faces_count(tets)
    assert set(np.unique(counts)) == {1, 2}
    assert (counts == 1).sum() == 2 * 2 * (31 * 31 + 39 * 31 + 39 * 31)


def test_comb_counts_and_nan_fields():
    gx, gq = _need("comb/combxyz.bin", "comb/combq.bin")
    m = _quiet(load_mesh, gx)
    assert (m.n_points, m.n_tets, m.n_degenerate) == (47025, 215040, 0)
    assert np.all(m.volumes > 0)  # VTK's 2 inverted tets were reoriented
    assert _quiet(load_mesh, gx, tets_per_hex=6).n_tets == 258048
    assert m.field_range("Density") == pytest.approx((0.1978, 0.7104), abs=1e-4)
    assert m.field_range("VelocityMagnitude") == pytest.approx((0.0, 1528.9), abs=0.1)
    assert "MachNumber" not in m.fields
    with pytest.raises(MeshError, match="'MachNumber' has 47025 NaN"):
        _quiet(read_plot3d, gx, field="MachNumber")


def test_post_counts_iblank_and_seam():
    gx, gq = _need("post/postxyz.bin", "post/postq.bin")
    a = read_plot3d_arrays(gx, gq)
    assert a["layout"].iblank and a["layout"].dims == (38, 76, 38)
    assert sorted(np.unique(a["iblank"]).tolist()) == [-1, 1]
    m = _quiet(load_mesh, gx)
    assert (m.n_points, m.n_tets, m.n_degenerate) == (109744 - 1444, 513375, 0)
    raw = _quiet(load_mesh, gx, weld_seams=False)
    assert raw.n_points == 109744 and raw.n_tets == 513375
    assert m.volume == pytest.approx(raw.volume, rel=1e-12)
    assert _quiet(load_mesh, gx, tets_per_hex=6).n_tets == 616050
    assert m.field_range("StagnationEnergy") == pytest.approx((-0.5415, 4.3958), abs=1e-4)
