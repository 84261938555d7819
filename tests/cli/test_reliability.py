"""Every bad input named, every warning one clean line: the exact messages of
the command line (docs/robustness.md, "Command line")."""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from slicer.cli import main
from slicer.io import mesh_formats

DATA = Path(os.environ.get("SLICER_DATA", "/nonexistent"))


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error(err):
    """The single error line of a failed run (no traceback, nothing else)."""
    assert "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("slicer: error: "), err
    return err[len("slicer: error: "):-1]


# ------------------------------------------------------------ option values
@pytest.mark.parametrize("value", ["0", "-1", "-0", "nan", "inf", "1e309"])
def test_unit_distance_zero_is_refused_like_minus_one(capsys, value):
    for cmd in ("render", "reference"):
        code, out, err = run(capsys, cmd, "default", "--unit-distance", value, "--size", "8x8")
        assert code == 1 and out == ""
        assert one_error(err) == f"--unit-distance must be positive, got {value}"


@pytest.mark.parametrize("option", ["--azimuth", "--elevation"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e309"])
def test_non_finite_angles_name_the_option_and_the_value(capsys, option, value):
    for cmd in ("render", "slice", "reference", "lod"):
        code, _, err = run(capsys, cmd, "default", f"{option}={value}")  # = for "-inf"
        assert code == 1
        assert one_error(err) == f"{option} must be a finite number, got {value}"


@pytest.mark.parametrize("argv, message", [
    (["render", "default", "--clip", "nan", "1"], "--clip must be a finite number, got nan"),
    (["render", "default", "--clip", "2", "1"],
     "--clip must be NEAR FAR with NEAR <= FAR, got 2 1"),
    (["slice", "default", "--clip", "0", "inf"], "--clip must be a finite number, got inf"),
    (["render", "default", "--view-angle", "nan"],
     "--view-angle must be a number in (0, 180), got nan"),
    (["reference", "default", "--view-angle", "180"],
     "--view-angle must be a number in (0, 180), got 180"),
    (["render", "default", "--spacing", "0"], "--spacing must be positive, got 0"),
    (["slice", "default", "--spacing", "nan"], "--spacing must be positive, got nan"),
    (["slice", "default", "--regions", "0"],
     "--regions must be an integer in [1, 10000000], got 0"),
    (["render", "default", "-n", "10000001"],
     "--regions must be an integer in [1, 10000000], got 10000001"),
    (["demo", "--regions", "-3"], "--regions must be an integer in [1, 10000000], got -3"),
    (["render", "default", "--repeat", "0"], "--repeat must be an integer at least 1, got 0"),
    (["render", "default", "--size", "0x8"], "--size must be positive, got '0x8'"),
    (["render", "default", "--size", "16385x1"],
     "--size must be between 1 and 16384 pixels a side, got 16385x1"),
    (["reference", "default", "--size", "1_0x4"],
     "--size must look like 512x512 (WxH), got '1_0x4'"),
    (["demo", "--size", "axb"], "--size must look like 512x512 (WxH), got 'axb'"),
    (["render", "default", "--lod", "1"], "--lod must be a reduction in [0, 1) or one of "
     "full, high, medium, low, lowest, got '1'"),
    (["render", "default", "--lod", "hihg"], "--lod must be a reduction in [0, 1) or one of "
     "full, high, medium, low, lowest, got 'hihg'; did you mean 'high'?"),
    (["lod", "default", "--levels", "0,0.5,nan"], "--levels must be reductions in [0, 1) or "
     "names of full, high, medium, low, lowest, got 'nan'"),
    (["lod", "default", "--weight", "0"], "--weight must be positive, got 0"),
    (["lod", "default", "--budget", "0"], "--budget must be a positive integer, got 0"),
    (["lod", "default", "--max-error", "-1"], "--max-error must be a number at least 0, got -1"),
    (["lod", "default", "--min-triangles", "-1"],
     "--min-triangles must be an integer at least 0, got -1"),
    (["render", "default", "--background", "2,0,0"], "--background: colour components must "
     "be in [0, 1] (sRGB-encoded), got [2.0, 0.0, 0.0]"),
    (["compare", "a.png", "b.png", "--background", "1,x,0"],
     "--background: a colour 'r,g,b' needs three numbers in [0, 1], got '1,x,0'"),
])
def test_every_numeric_option_is_checked_where_it_enters(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    assert one_error(err) == message


def test_values_that_are_no_numbers_are_one_line_usage_errors(capsys):
    code, _, err = run(capsys, "render", "default", "--azimuth", "thirty")
    assert code == 2
    assert one_error(err) == ("argument --azimuth: a number expected, got 'thirty' "
                              "(see 'slicer render --help')")
    code, _, err = run(capsys, "slice", "default", "--regions", "1_0")
    assert code == 2 and "an integer expected, got '1_0'" in one_error(err)
    code, _, err = run(capsys, "render")
    assert code == 2 and one_error(err) == ("the following arguments are required: MESH "
                                            "(see 'slicer render --help')")


def test_zero_angles_and_valid_values_still_work(capsys, gl_context):
    code, out, _ = run(capsys, "render", "default", "-n", "4", "--size", "8x8", "--repeat", "1",
                       "--azimuth", "0", "--unit-distance", "0.5", "--clip", "-1", "1",
                       "--json")
    assert code == 0 and json.loads(out)["n_planes"] >= 1


# ------------------------------------------------------------------ files
def test_dev_null_is_not_a_mesh_with_the_supported_formats(capsys):
    code, out, err = run(capsys, "render", "/dev/null")
    assert code == 1 and out == ""
    assert one_error(err) == ("/dev/null: not a mesh file: a character device, not a regular "
                              f"file; {mesh_formats()}")
    assert ".vtu" in mesh_formats() and ".off" in mesh_formats()


def test_file_problems_are_told_apart(capsys, tmp_path, monkeypatch):
    txt = tmp_path / "notes.txt"
    txt.write_text("hello\n")
    noext = tmp_path / "mesh"
    noext.write_text("2 1\n")
    scene = tmp_path / "s.toml"
    scene.write_text("[mesh]\nsource = 'default'\n")
    cases = [
        (tmp_path / "missing.vtu", "no such file"),
        (tmp_path, "is a directory, not a mesh file"),
        (txt, f"not a mesh file: unknown format '.txt'; {mesh_formats()}"),
        (noext, f"not a mesh file: no file extension to tell its format; {mesh_formats()}"),
        (scene, "not a mesh file: a scene file (slicer render and slicer reference read scene "
                f"files); {mesh_formats()}"),
    ]
    for path, why in cases:
        code, _, err = run(capsys, "info", path)
        assert code == 1 and one_error(err) == f"{path}: {why}"
    segy = tmp_path / "survey.segy"  # VTK's SEG-Y reader segfaults on an empty file
    segy.write_bytes(b"")
    code, _, err = run(capsys, "info", segy)
    assert one_error(err) == f"{segy}: not a mesh file: unknown format '.segy'; {mesh_formats()}"
    fifo = tmp_path / "pipe.vtk"
    os.mkfifo(fifo)  # named, never opened (that would block)
    code, _, err = run(capsys, "info", fifo)
    assert one_error(err) == (f"{fifo}: not a mesh file: a FIFO (named pipe), not a regular "
                              f"file; {mesh_formats()}")
    # unreadable (the tests run as root, which ignores permission bits: simulate the refusal)
    vtu = tmp_path / "locked.vtu"
    vtu.write_bytes(b"<VTKFile/>")
    real_open = open

    def refuse(path, *a, **k):
        if os.fspath(path) == str(vtu):
            raise PermissionError(13, "Permission denied", str(vtu))
        return real_open(path, *a, **k)
    monkeypatch.setattr("builtins.open", refuse)
    code, _, err = run(capsys, "info", vtu)
    assert one_error(err) == f"{vtu}: cannot read: Permission denied"


def test_a_missing_scene_and_odd_images_are_named(capsys, tmp_path):
    code, _, err = run(capsys, "render", tmp_path / "none.toml")
    assert code == 1 and one_error(err) == f"{tmp_path / 'none.toml'}: no such scene file"
    (tmp_path / "d.toml").mkdir()
    code, _, err = run(capsys, "render", tmp_path / "d.toml")
    assert one_error(err) == f"{tmp_path / 'd.toml'}: is a directory, not a scene file"
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"[mesh]\nsource = '\xe9'\n")
    code, _, err = run(capsys, "render", bad)
    assert one_error(err) == f"{bad}: not a scene file: not UTF-8 text (TOML)"
    code, _, err = run(capsys, "compare", "/dev/null", tmp_path / "x.png")
    assert one_error(err) == ("REFERENCE /dev/null: not an image file: a character device, "
                              "not a regular file")
    (tmp_path / "x.png").write_bytes(b"not a png")
    code, _, err = run(capsys, "compare", tmp_path / "x.png", tmp_path / "x.png")
    assert one_error(err) == (f"REFERENCE {tmp_path / 'x.png'}: not an image (PNG or another "
                              "format Pillow reads)")


def test_avs_ucd_files_that_crash_vtk_are_mesh_errors(tmp_path):
    """VTK's UCD reader segfaults on a data label without a unit (KVS.data's spx.inp has
    one) and hangs on absurd counts: both are refused before VTK reads the file."""
    import slicer
    from slicer.errors import MeshError
    nodes = "1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n"
    good = "4 1 1 0 0\n" + nodes + "1 1 tet 1 2 3 4\n1 1\ndensity, none\n" + \
        "".join(f"{i} {i / 10}\n" for i in range(1, 5))
    p = tmp_path / "t.inp"
    p.write_text(good)
    mesh = slicer.load_mesh(p)
    assert mesh.n_tets == 1 and list(mesh.fields) == ["density"]
    for text, why in ((good.replace("density, none", "density,"), "line 8: node-data label "
                       "'density,' needs a unit after a comma"),
                      ("999999999 1 0 0 0\n" + nodes, "line 1: the header announces 999999999 "
                       "nodes"),
                      (good.replace("tet 1 2 3 4", "tet 1 2 3 9"), "line 6: cell refers to "
                       "node 9, which the file does not define"),
                      (good.replace("tet 1 2 3 4", "hex 1 2 3 4"), "line 6: a hex cell has 8 "
                       "nodes, got 4")):
        p.write_text(text)
        with pytest.raises(MeshError, match="^" + str(p).replace(".", r"\.") + ": " + why):
            slicer.load_mesh(p)
    if (DATA / "spx" / "spx.inp").exists():
        with pytest.raises(MeshError, match="line 15835: node-data label 'density,' needs a "
                                            "unit"):
            slicer.load_mesh(DATA / "spx" / "spx.inp")


# ----------------------------------------------------------------- scenes
def _scene(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text('[mesh]\nsource = "default"\n[image]\nsize = [16, 12]\n'
                 '[slicing]\nregions = 4\n' + text)
    return p


def test_a_typo_in_a_scene_warns_with_the_closest_key_and_still_renders(capsys, tmp_path,
                                                                        gl_context):
    typo = _scene(tmp_path, "[view]\nazimut = 30\n")
    plain = _scene(tmp_path, "", "plain.toml")
    code, out, err = run(capsys, "render", typo, "--out", tmp_path / "typo.png", "--json",
                         "--repeat", "1")
    assert code == 0 and json.loads(out)["n_planes"] == 4  # JSON on stdout stays clean
    assert err == (f"slicer: warning: {typo}: unknown key 'azimut' in [view] has no effect; "
                   "did you mean 'azimuth'?\n")
    assert run(capsys, "render", plain, "--out", tmp_path / "plain.png", "--repeat", "1",
               "--json")[0] == 0
    assert (tmp_path / "typo.png").read_bytes() == (tmp_path / "plain.png").read_bytes()
    code, out, err = run(capsys, "render", typo, "--strict", "--out", tmp_path / "strict.png")
    assert code == 1 and out == "" and not (tmp_path / "strict.png").exists()
    assert one_error(err) == (f"{typo}: unknown key 'azimut' in [view] has no effect; did you "
                              "mean 'azimuth'? (--strict: warnings are errors)")
    code, _, err = run(capsys, "render", typo, "-q", "--repeat", "1")
    assert code == 0 and err == ""


def test_unknown_tables_extra_and_type_errors(capsys, tmp_path, gl_context):
    table = _scene(tmp_path, "[veiw]\nazimuth = 30\n")
    code, _, err = run(capsys, "render", table, "--repeat", "1", "-q")
    assert code == 0
    code, _, err = run(capsys, "render", table, "--repeat", "1", "--strict")
    assert code == 1 and one_error(err) == (f"{table}: unknown table [veiw] has no effect; did "
                                            "you mean [view]? (--strict: warnings are errors)")
    extra = _scene(tmp_path, "[extra]\nparaview_colormap = 'Jet'\nzoom = 2\n")
    code, _, err = run(capsys, "render", extra, "--repeat", "1", "--strict")
    assert code == 0 and "warning" not in err
    for text, message in (
            ("[view]\nazimuth = 'thirty'\n", "[view] azimuth must be a finite number, got "
                                             "'thirty'"),
            ("[view]\nazimuth = true\n", "[view] azimuth must be a finite number, got True"),
            ("[view]\nelevation = nan\n", "[view] elevation must be a finite number, got nan"),
            ("[view]\nparallel_scale = 0\n", "[view] parallel_scale must be positive or 'auto', "
                                             "got 0"),
            ("[transfer]\npreset = 'viridis'\nunit_distance = 0\n",
             "[transfer] unit_distance must be positive, got 0"),
            ("[transfer]\npreset = 'viridis'\ncolor_space = 'lab'\n",
             "[transfer] color_space must be one of srgb, oklab, cielab, cam16ucs, got 'lab'; "
             "did you mean 'oklab'?"),
            ("[transfer]\ncolors = [[0.0, '#000000'], [1.0, '#ffffff']]\nopacity = true\n",
             "[transfer] opacity must be a list of [position, value] pairs, got True"),
            ("[render]\nopacity_model = 'vtk_image'\n", "[render] opacity_model must be one of "
             "exponential, vtk-image, got 'vtk_image'; did you mean 'vtk-image'?")):
        p = _scene(tmp_path, text, "bad.toml")
        code, _, err = run(capsys, "render", p)
        assert code == 1 and one_error(err) == f"{p}: {message}"
    p = tmp_path / "top.toml"
    p.write_text('source = "default"\n[image]\nsize = [8, 8]\n[slicing]\nregions = 2\n')
    code, _, err = run(capsys, "render", p, "--repeat", "1")
    assert code == 0 and err.startswith(f"slicer: warning: {p}: unknown top-level key 'source' "
                                        "has no effect; did you mean 'source' in [mesh]?\n")
    p.write_text('[mesh]\nsource = 5\n')
    code, _, err = run(capsys, "render", p)
    assert one_error(err) == f"{p}: [mesh] source must be a string, got 5"
    p = tmp_path / "regions.toml"
    p.write_text('[mesh]\nsource = "default"\n[slicing]\nregions = 2.5\n')
    code, _, err = run(capsys, "render", p)
    assert one_error(err) == (f"{p}: [slicing] regions must be an integer in [1, 10000000] or "
                              "'nyquist', got 2.5")


def test_scene_key_registry_is_one_line_per_key():
    """The perspective issue adds keys as one entry each; every table has its checks."""
    from slicer.pipeline.scene import Scene
    from slicer.pipeline.scene_keys import _FIELDS, SCENE_KEYS
    fields = set(Scene.__dataclass_fields__)
    for table, keys in SCENE_KEYS.items():
        if keys is None:
            assert table == "extra"
            continue
        for key, check in keys.items():
            assert callable(check)
            name = _FIELDS.get((table, key), key)
            assert table == "transfer" or name in fields or key == "cell_to_point", key


# --------------------------------------------------------------- warnings
@pytest.mark.skipif(not (DATA / "bluntfin").is_dir(), reason="data directory absent")
def test_blunt_fins_dropped_cells_are_one_warning_line_and_json_stays_clean():
    r = subprocess.run([sys.executable, "-m", "slicer", "info", "bluntfin", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and json.loads(r.stdout)["n_degenerate"] == 77
    xyz = DATA / "bluntfin" / "bluntfinxyz.bin"
    assert r.stderr == (f"slicer: warning: {xyz}: dropped 77 zero-volume and 0 invalid cells "
                        "of 187395\n")
    r = subprocess.run([sys.executable, "-m", "slicer", "info", "bluntfin", "--strict"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == (f"slicer: error: {xyz}: dropped 77 zero-volume and 0 invalid cells of "
                        "187395 (--strict: warnings are errors)\n")
    r = subprocess.run([sys.executable, "-m", "slicer", "info", "bluntfin", "-q"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stderr == ""


def test_warnings_are_one_line_once_each_without_source_paths(capsys):
    from slicer.cli._warnings import cli_warnings
    from slicer.errors import StrictError
    with cli_warnings():
        for _ in range(3):
            warnings.warn("first\n  second line")
        warnings.warn("other", RuntimeWarning)
        warnings.warn("old API", DeprecationWarning)
        warnings.warn("old pyvista API", type("PyVistaDeprecationWarning", (Warning,), {}))
    assert capsys.readouterr().err == ("slicer: warning: first second line\n"
                                       "slicer: warning: other\n")
    with cli_warnings(quiet=True):
        warnings.warn("hidden")
    assert capsys.readouterr().err == ""
    with pytest.raises(StrictError, match=r"^boom \(--strict: warnings are errors\)$"):
        with cli_warnings(strict=True):
            warnings.warn("boom")


def test_pyvista_loads_raise_no_deprecation_warning(tmp_path):
    """Every path through pyvista (tets, hexahedra triangulated, image data, multiblock,
    cell data converted) is free of deprecation warnings: they are fixed at the source."""
    import pyvista as pv

    import slicer
    hexes = pv.ImageData(dimensions=(3, 3, 3)).cast_to_unstructured_grid()
    hexes.point_data["s"] = np.arange(hexes.n_points, dtype=float)
    hexes.cell_data["c"] = np.arange(hexes.n_cells, dtype=float)
    hexes.save(tmp_path / "h.vtu")
    hexes.save(tmp_path / "h.vtk")
    pv.MultiBlock([hexes]).save(tmp_path / "m.vtm")
    img = pv.ImageData(dimensions=(3, 3, 3))
    img.point_data["s"] = np.arange(27, dtype=float)
    img.save(tmp_path / "i.vti")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for name in ("h.vtu", "h.vtk", "m.vtm", "i.vti"):
            slicer.load_mesh(tmp_path / name)
        slicer.load_mesh(tmp_path / "h.vtu", cell_to_point=True)
        slicer.io.to_pyvista(slicer.load_mesh("default"))
    dep = [w for w in caught if issubclass(w.category, (DeprecationWarning, FutureWarning))
           or "Deprecation" in w.category.__name__]
    assert dep == [], [str(w.message) for w in dep]


# --------------------------------------------------------------- outputs
def test_outputs_of_every_command_are_checked_before_the_work(capsys, tmp_path):
    (tmp_path / "afile").write_text("x")
    for argv, option in ((["slice", "default", "--out", tmp_path], "--out"),
                         (["reference", "default", "--save-npy", tmp_path / "afile" / "x.npy"],
                          "--save-npy"),
                         (["compare", "a.png", "b.png", "--heatmap", tmp_path], "--heatmap"),
                         (["lod", "default", "--out", tmp_path / "afile"], "--out")):
        code, _, err = run(capsys, *argv)
        assert code == 1 and one_error(err).startswith(option), err
    assert sorted(os.listdir(tmp_path)) == ["afile"]
