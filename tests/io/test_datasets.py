"""The dataset registry: names, infos in the scene layout, data-dir lookup and
its errors, checksums, the generated ``big`` mesh, and ``slicer datasets``."""

import hashlib
import json
import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slicer.io import datasets as ds
from slicer.cli import main
from slicer.errors import DatasetError, FieldError, MeshError
from slicer.io import load_mesh

DATA = Path(os.environ["SLICER_DATA"]) if os.environ.get("SLICER_DATA") else None
REAL = ("spx", "bluntfin", "comb", "post")
TRANSFER_KEYS = {"range", "color_space", "colors", "opacity", "unit_distance"}
VIEW_KEYS = {"direction", "view_up", "azimuth", "elevation", "parallel_scale"}


def _need(name):
    if DATA is None or not ds.is_present(name, DATA):
        pytest.skip(f"data directory absent or lacks {name!r} "
                    f"(SLICER_DATA={os.environ.get('SLICER_DATA')!r})")
    return DATA


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **kw)


def test_names():
    assert ds.names() == ("spx", "bluntfin", "comb", "post", "default", "default-series", "big", "huge",
                          "quake", "quake-small")
    with pytest.raises(DatasetError, match="datasets are: spx, bluntfin"):
        ds.get_info("bluntfn")
    with pytest.raises(DatasetError, match="no such file or dataset"):
        load_mesh("bluntfn")


@pytest.mark.parametrize("name", ["spx", "bluntfin", "comb", "post", "default", "default-series",
                                  "big"])
def test_info_is_in_the_scene_layout(name):
    info = ds.get_info(name)
    assert set(info.transfer) == TRANSFER_KEYS
    assert set(info.view) == VIEW_KEYS
    t = info.transfer
    assert t["range"] == "auto" and t["color_space"] == "srgb" and t["unit_distance"] > 0
    for pos, colour in t["colors"]:
        assert 0.0 <= pos <= 1.0 and isinstance(colour, str) and colour.startswith("#")
    for pos, a in t["opacity"]:
        assert 0.0 <= pos <= 1.0 and a >= 0.0
    assert [p for p, _ in t["colors"]] == sorted(p for p, _ in t["colors"])
    ps = info.view["parallel_scale"]
    assert len(info.view["direction"]) == 3 and (ps == "auto" or ps > 0)
    # the renderer's own parsers accept them, and they are TOML-ready
    from slicer.colour.transfer import TransferFunction
    from slicer.model.view import View
    TransferFunction.from_dict(info.transfer)
    v = info.view
    View.create(v["direction"], v["view_up"], azimuth=v["azimuth"], elevation=v["elevation"])
    import tomli_w
    tomli_w.dumps({"transfer": info.transfer, "view": info.view})
    # get_info hands out copies
    info.transfer["unit_distance"] = -1
    assert ds.get_info(name).transfer["unit_distance"] > 0


@pytest.mark.parametrize("name", ["spx", "bluntfin", "comb", "post", "default", "default-series",
                                  "big"])
def test_load_scene_is_the_registered_scene(name):
    """``slicer.datasets.load_scene``: the info's view and transfer tables as a Scene
    whose source is the name (what the CLI, the demo and the experiments render)."""
    import slicer
    from slicer.colour.transfer import TransferFunction
    info = ds.get_info(name)
    s = slicer.datasets.load_scene(name)
    assert s.source == name
    assert s.transfer == TransferFunction.from_dict(info.transfer)
    v = info.view
    assert (s.direction, s.view_up) == (tuple(v["direction"]), tuple(v["view_up"]))
    assert (s.azimuth, s.elevation) == (v["azimuth"], v["elevation"])
    assert s.parallel_scale == (None if v["parallel_scale"] == "auto" else v["parallel_scale"])


@pytest.mark.parametrize("name", REAL)
def test_info_files_have_checksums_and_upstream(name):
    info = ds.get_info(name)
    assert info.files and info.fetchable and info.provenance and info.licence
    for f in info.files + info.extras:
        assert len(info.sha256[f]) == 64
        assert info.url(f).startswith("https://raw.githubusercontent.com/")
        assert info.url(f).endswith(Path(f).name)


@pytest.mark.parametrize("name", REAL)
def test_present_files_match_the_registered_checksums(name):
    root = _need(name)
    info = ds.get_info(name)
    for f in info.files:  # present (``_need``): every one is checked
        assert ds.sha256_file(root / f) == info.sha256[f], f
    for f in info.extras:  # optional files: checked where present
        if (root / f).is_file():
            assert ds.sha256_file(root / f) == info.sha256[f], f


@pytest.mark.parametrize("name", REAL)
def test_counts_match_the_data_readme(name):
    root = _need(name)
    info = ds.get_info(name)
    m = _quiet(ds.load_dataset, name, data_dir=root)
    c = info.counts
    # n_tets counts kept tets; dropped zero-volume tets are counted in n_degenerate
    assert m.n_tets + m.n_degenerate == c["n_tets"]
    assert m.n_degenerate == c["n_degenerate"]
    assert m.n_points == c.get("n_points_welded", c["n_points"])
    assert list(m.fields)[0] == info.default_field
    assert np.all(np.isfinite(m.field(info.default_field)))
    lo, hi = m.field_range(info.default_field)
    assert hi > lo  # a default field that varies


def test_spx_field_range_and_paper_count():
    root = _need("spx")
    m = ds.load_dataset("spx", data_dir=root)
    assert m.field_range() == pytest.approx(tuple(ds.get_info("spx").counts["field_range"]),
                                            abs=5e-4)


def test_bluntfin_options_pass_through():
    root = _need("bluntfin")
    m6 = _quiet(ds.load_dataset, "bluntfin", data_dir=root, tets_per_hex=6)
    c = ds.get_info("bluntfin").counts
    assert (m6.n_tets + m6.n_degenerate, m6.n_degenerate) == (c["n_tets_6"], c["n_degenerate_6"])
    m = _quiet(ds.load_dataset, "bluntfin", data_dir=root, field="Pressure")
    assert list(m.fields)[0] == "Pressure"
    assert m.e_min == pytest.approx(c["e_min"], rel=1e-4)


def test_comb_nan_field_is_the_mesh_error():
    root = _need("comb")
    with pytest.raises(MeshError, match="NaN or infinite"):
        _quiet(ds.load_dataset, "comb", data_dir=root, field="Entropy")
    with pytest.raises(FieldError, match="no PLOT3D field"):
        ds.load_dataset("comb", data_dir=root, field="Nope")


def test_post_seam_option():
    root = _need("post")
    m = _quiet(ds.load_dataset, "post", data_dir=root, weld_seams=False)
    assert m.n_points == ds.get_info("post").counts["n_points"]


# ------------------------------------------------------------ lookup
def _spx_copy(tmp_path):
    src = _need("spx")
    d = tmp_path / "data"
    (d / "spx").mkdir(parents=True)
    shutil.copy(src / "spx" / "spx.off", d / "spx" / "spx.off")
    return d


def test_lookup_order_explicit_then_env(tmp_path, monkeypatch):
    d = _spx_copy(tmp_path)
    monkeypatch.setenv(ds.ENV_VAR, str(tmp_path / "elsewhere"))
    assert ds.find_files("spx", d) == [d / "spx" / "spx.off"]          # explicit wins
    with pytest.raises(DatasetError):
        ds.find_files("spx")
    monkeypatch.setenv(ds.ENV_VAR, str(d))
    assert ds.find_files("spx") == [d / "spx" / "spx.off"]
    assert load_mesh("spx").n_tets == 12936


def test_missing_dataset_says_where_and_how(tmp_path, monkeypatch):
    monkeypatch.setenv(ds.ENV_VAR, str(tmp_path / "empty"))
    with pytest.raises(DatasetError) as exc:
        ds.load_dataset("bluntfin")
    msg = str(exc.value)
    assert str(tmp_path / "empty") in msg and "$SLICER_DATA" in msg
    assert "slicer datasets fetch bluntfin" in msg and "bluntfinxyz.bin" in msg
    monkeypatch.delenv(ds.ENV_VAR)
    monkeypatch.setattr(ds, "USER_DATA_DIR", tmp_path / "user")
    with pytest.raises(DatasetError, match=r"\$SLICER_DATA is not set") as exc:
        ds.load_dataset("spx")
    assert str(tmp_path / "user") in str(exc.value)
    # the CLI prints it as one line and exits 1
    monkeypatch.setenv(ds.ENV_VAR, str(tmp_path / "empty"))
    assert main(["info", "spx"]) == 1


def test_modified_copy_warns(tmp_path):
    d = _spx_copy(tmp_path)
    p = d / "spx" / "spx.off"
    p.write_text(p.read_text().replace("0.044499", "0.044500", 1))
    with pytest.warns(UserWarning, match="differs from the registered copy"):
        m = ds.load_dataset("spx", data_dir=d)
    assert m.n_tets == 12936


def test_default_dataset():
    m = ds.load_dataset("default")
    assert (m.n_points, m.n_tets) == (ds.get_info("default").counts["n_points"],
                                      ds.get_info("default").counts["n_tets"])
    assert ds.is_present("default")
    with pytest.raises(DatasetError, match="do not apply"):
        ds.load_dataset("default", tets_per_hex=6)


@pytest.fixture
def local_server(tmp_path):
    """An HTTP server on localhost serving ``tmp_path / "www"`` (nothing leaves the machine);
    yields (base URL, the served directory, the list of requested paths)."""
    import functools
    import http.server
    import threading

    root = tmp_path / "www"
    root.mkdir()
    requested = []

    class Handler(http.server.SimpleHTTPRequestHandler):
        def do_GET(self):
            requested.append(self.path)
            super().do_GET()

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(Handler, directory=str(root)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", root, requested
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def test_download_checks_sha256(tmp_path, local_server):
    """``download`` (pooch) from a local HTTP server: right and wrong checksums, a file
    already there, a missing URL."""
    import pooch
    base, www, requested = local_server
    (www / "src.bin").write_bytes(b"some bytes" * 100)
    good = ds.sha256_file(www / "src.bin")
    assert good == hashlib.sha256(b"some bytes" * 100).hexdigest()
    assert good == pooch.file_hash(str(www / "src.bin"), alg="sha256")
    out = tmp_path / "out"
    dest = ds.download(f"{base}/src.bin", out / "a.bin", good, progress=False)
    assert dest == out / "a.bin" and dest.read_bytes() == (www / "src.bin").read_bytes()
    assert requested == ["/src.bin"]
    # present with the right checksum: kept, not downloaded again
    ds.download(f"{base}/src.bin", out / "a.bin", good, progress=False)
    assert requested == ["/src.bin"]
    # a wrong checksum: the download is discarded, nothing is left behind
    with pytest.raises(DatasetError, match=r"src.bin: the download's sha256 differs from the "
                                           r"registered one .*expected sha256:0{64}"):
        ds.download(f"{base}/src.bin", out / "b.bin", "0" * 64, progress=False)
    assert sorted(os.listdir(out)) == ["a.bin"]
    # a damaged copy in place is replaced by a good download
    (out / "a.bin").write_bytes(b"damaged")
    ds.download(f"{base}/src.bin", out / "a.bin", good, progress=False)
    assert ds.sha256_file(out / "a.bin") == good and sorted(os.listdir(out)) == ["a.bin"]
    with pytest.raises(DatasetError, match=r"cannot download http://127.0.0.1:\d+/nope.bin"):
        ds.download(f"{base}/nope.bin", out / "c.bin", progress=False)
    assert sorted(os.listdir(out)) == ["a.bin"]


def test_fetch_into_the_data_directory_layout(tmp_path, local_server, monkeypatch):
    """``fetch`` puts a dataset's files (and extras) at ``data_dir/<name>/<file>`` and
    they load; served from the shared data directory by a local server."""
    src = _need("spx")
    base, www, requested = local_server
    info = ds.get_info("spx")
    for rel in info.files + info.extras:
        (www / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src / rel, www / rel)
    monkeypatch.setattr(ds.DatasetInfo, "url", lambda self, f: f"{base}/{f}")
    root = tmp_path / "data"
    paths = ds.fetch("spx", root, progress=False)
    assert paths == [root / rel for rel in info.files + info.extras]
    assert all(ds.sha256_file(p) == info.sha256[rel] for p, rel in zip(paths, info.files + info.extras))
    assert ds.find_files("spx", root) == [root / "spx" / "spx.off"]
    n = len(requested)
    assert ds.fetch("spx", root, extras=False, progress=False) == [root / "spx" / "spx.off"]
    assert len(requested) == n  # already there
    assert ds.load_dataset("spx", data_dir=root).n_tets == 12936


def test_cli_fetch_and_its_checksum_error(tmp_path, local_server, monkeypatch, capsys):
    src = _need("spx")
    base, www, _ = local_server
    (www / "spx").mkdir()
    shutil.copyfile(src / "spx" / "spx.off", www / "spx" / "spx.off")
    monkeypatch.setattr(ds.DatasetInfo, "url", lambda self, f: f"{base}/{f}")
    root = tmp_path / "data"
    assert main(["datasets", "fetch", "spx", "--no-extras", "--data-dir", str(root),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["files"] == [str(root / "spx" / "spx.off")]
    (www / "spx" / "spx.off").write_bytes(b"OFF\n0 0 0\n")  # upstream changed
    other = tmp_path / "other"
    assert main(["datasets", "fetch", "spx", "--no-extras", "--data-dir", str(other)]) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after pooch's progress bar
    assert last.startswith("slicer: error:") and "spx.off: the download's sha256 differs" in last
    assert list((other / "spx").iterdir()) == []  # nothing left behind


# --------------------------------------------------------------- big
@settings(max_examples=25, deadline=None)
@given(dims=st.tuples(st.integers(2, 4), st.integers(2, 4), st.integers(2, 4)),
       factor=st.integers(1, 3), seed=st.integers(0, 100))
def test_refine_grid_is_trilinear(dims, factor, seed):
    rng = np.random.default_rng(seed)
    ni, nj, nk = dims
    n = ni * nj * nk
    vals = rng.normal(size=(n, 2))
    new, out = ds.refine_grid(dims, vals, factor)
    assert new == tuple((d - 1) * factor + 1 for d in dims)
    # original points keep their values exactly
    grid = out.reshape(new[2], new[1], new[0], 2)
    np.testing.assert_array_equal(grid[::factor, ::factor, ::factor].reshape(-1, 2), vals)
    # a trilinear function of the indices is reproduced exactly
    k, j, i = np.meshgrid(np.arange(nk), np.arange(nj), np.arange(ni), indexing="ij")
    f = (1 + i + 2 * j) * (3 - k) + i * j * k
    _, g = ds.refine_grid(dims, f.reshape(-1, 1).astype(float), factor)
    K, J, I = np.meshgrid(*(np.arange(d) / factor for d in new[::-1]), indexing="ij")
    np.testing.assert_allclose(g.ravel(), ((1 + I + 2 * J) * (3 - K) + I * J * K).ravel(),
                               atol=1e-12)


def test_big_from_bluntfin():
    root = _need("bluntfin")
    info = ds.get_info("big", root)
    assert "Blunt fin" in info.provenance
    from slicer.io.plot3d import _read_plot3d_cached
    blunt = _quiet(ds.load_dataset, "bluntfin", data_dir=root)   # the reader's cache holds it
    ds._big_bluntfin.cache_clear()
    cached_before = _read_plot3d_cached.cache_info().currsize
    m = ds.load_dataset("big", data_dir=root)
    assert m.n_tets >= 1_000_000
    assert m.n_tets + m.n_degenerate == info.counts["n_tets"]
    assert (m.n_points, m.n_degenerate) == (info.counts["n_points"], info.counts["n_degenerate"])
    # the refinement fills the same volume and keeps the grid points' values
    assert m.volume == pytest.approx(blunt.volume, rel=1e-9)
    np.testing.assert_allclose(m.bounds, blunt.bounds)
    assert m.field_range("Density") == pytest.approx(blunt.field_range("Density"))
    assert ds.load_dataset("big", data_dir=root) is m  # cached
    # the temporary refined files did not enter the reader's cache
    assert _read_plot3d_cached.cache_info().currsize == cached_before
    with pytest.raises(MeshError, match="unknown PLOT3D reader options"):
        ds.load_dataset("big", data_dir=root, bogus=1)
    with pytest.raises(FieldError):
        ds.load_dataset("big", data_dir=root, field="Nope")


@pytest.mark.slow
def test_big_without_data(tmp_path, monkeypatch):
    monkeypatch.setenv(ds.ENV_VAR, str(tmp_path))
    monkeypatch.setattr(ds, "USER_DATA_DIR", tmp_path / "none")
    info = ds.get_info("big")
    assert "embedded" in info.title and "default_mesh" in info.provenance
    m = ds.load_dataset("big")
    assert m.n_tets == info.counts["n_tets"] >= 1_000_000
    assert m.n_points == info.counts["n_points"] and m.source == "big"


# --------------------------------------------------------------- CLI
def test_cli_datasets_json(capsys):
    assert main(["datasets", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in out["datasets"]] == list(ds.names())
    for r in out["datasets"]:
        assert {"name", "title", "counts", "present", "default_field"} <= set(r)
    assert out["data_dirs"]


def test_cli_datasets_check(capsys):
    _need("spx")
    assert main(["datasets", "--check", "--json", "--data-dir", str(DATA)]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)["datasets"]}
    assert rows["spx"]["checksums_ok"] is True and rows["default"]["checksums_ok"] is None


def test_cli_info_lists_plot3d_fields(capsys):
    _need("bluntfin")
    assert main(["info", "bluntfin", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"Density", "Pressure", "VelocityMagnitude", "StagnationEnergy"} <= set(out["fields"])
    assert (out["n_points"], out["n_tets"], out["n_degenerate"]) == (40960, 187318, 77)
    assert out["e_min"] == pytest.approx(6.7711e-4, rel=1e-4)
    assert out["nyquist_regions"] == int(np.floor(5.72425 / out["e_min"])) + 1
    assert main(["info", "bluntfin", "--field", "Pressure", "--json"]) == 0
    assert list(json.loads(capsys.readouterr().out)["fields"]) == ["Pressure"]


def test_cli_info_nan_field_error(capsys):
    _need("comb")
    assert main(["info", "comb", "--field", "MachNumber"]) == 1
    *warned, err = capsys.readouterr().err.splitlines()  # warnings first, one line each
    assert all(w.startswith("slicer: warning:") for w in warned)
    assert err.startswith("slicer: error:") and "NaN" in err and "combxyz.bin" in err


def test_registered_colours_are_matplotlib_entries():
    """The registry's viridis and cool-warm control colours are entries of the presets'
    tables (matplotlib's viridis 0, 32, ..., 224, 255; Moreland's 0, 8, ..., 32)."""
    from slicer.io import _registry
    from slicer.colour.transfer import colormap_points
    viridis = [c for _, c in colormap_points("viridis", 256)]
    assert list(_registry._VIRIDIS9) == viridis[::32] + viridis[-1:]
    coolwarm = [c for _, c in colormap_points("coolwarm", 33)]
    assert list(_registry._COOLWARM5) == coolwarm[::8]
