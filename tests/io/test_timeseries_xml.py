"""VTK XML files as simulations write them: compressed (zlib, LZ4, LZMA) and
base64 payloads, inline and appended, pass the structural check of
``slicer.io.vtk_xml`` and load; truncated or forged ones get one clear error
before VTK reads them (in a forked child, in case VTK crashes)."""

import base64
import re
import struct

import numpy as np
import pytest

from _isolated import run_isolated
from _meshes import box_mesh
from slicer.errors import MeshError
from slicer.io.pyvista import XML_COMPRESSORS, write_vtk_xml
from slicer.io.vtk_xml import check_vtk_xml

MESH = box_mesh((4, 3, 2))
LAYOUTS = [(c, m, h) for c in XML_COMPRESSORS for m in ("binary", "appended", "appended-base64")
           for h in ("UInt32", "UInt64")]


def _load(path):
    import warnings
    warnings.simplefilter("ignore")
    import slicer
    m = slicer.load_mesh(path)
    return {"points": m.points, "tets": m.tets, "s": m.field("s")}


def load_isolated(path):
    out = run_isolated(_load, str(path), timeout=60)
    assert out.kind in ("ok", "raised"), out  # never a crash or a hang
    return out


@pytest.mark.parametrize("compressor,mode,header", LAYOUTS)
def test_every_payload_layout_passes_the_check_and_loads(tmp_path, compressor, mode, header):
    p = write_vtk_xml(MESH, tmp_path / "m.vtu", compressor=compressor, data_mode=mode,
                      header_type=header, block_size=256)  # several blocks per array
    text = p.read_bytes()
    if compressor:
        assert b"compressor=" in text
    info = check_vtk_xml(p)
    assert info["payloads"] == info["arrays"] >= 5  # every binary array checked
    out = load_isolated(p)
    assert out.kind == "ok", out
    assert np.array_equal(out.value["points"], MESH.points)
    assert np.array_equal(out.value["s"], MESH.field("s"))
    assert np.array_equal(np.sort(out.value["tets"], axis=1), np.sort(MESH.tets, axis=1))


@pytest.mark.parametrize("compressor,mode,header", LAYOUTS[::2])
def test_truncated_files_get_a_clear_error(tmp_path, compressor, mode, header):
    p = write_vtk_xml(MESH, tmp_path / "m.vtu", compressor=compressor, data_mode=mode,
                      header_type=header, block_size=256)
    data = p.read_bytes()
    bad = tmp_path / "cut.vtu"
    for frac in (0.3, 0.5, 0.7, 0.9, 0.99):
        bad.write_bytes(data[: int(len(data) * frac)])
        with pytest.raises(MeshError, match=r"cut.vtu: .*truncated"):
            check_vtk_xml(bad)
        if frac == 0.5:  # and through load_mesh, VTK never reached
            out = load_isolated(bad)
            assert out.kind == "raised" and "cut.vtu" in out.message and \
                "truncated" in out.message


def _compressed(tmp_path, mode="appended", compressor="zlib"):
    p = write_vtk_xml(MESH, tmp_path / "m.vtu", compressor=compressor, data_mode=mode,
                      header_type="UInt32", block_size=256)
    return p.read_bytes()


def test_forged_block_headers(tmp_path):
    data = _compressed(tmp_path)
    start = data.index(b"_", data.index(b"<AppendedData")) + 1
    bad = tmp_path / "bad.vtu"

    def forge(offset, value, match):
        b = bytearray(data)
        b[start + offset:start + offset + 4] = struct.pack("<I", value)
        bad.write_bytes(bytes(b))
        with pytest.raises(MeshError, match=match):
            check_vtk_xml(bad)
        assert load_isolated(bad).kind == "raised"
    # the first array's header: [n_blocks, block_size, last_size, c_1 ...]
    forge(0, 2 ** 31, "compressed blocks cannot fit")
    forge(4, 2 ** 31, "cannot hold|inconsistent")            # a block of 2 GB from a few bytes
    forge(8, 300, "inconsistent")                            # last block larger than a block
    forge(12, 10 ** 6, "truncated")                          # a block beyond the file
    forge(4, 240, "counts need")                             # the wrong number of values


def test_forged_attributes_and_base64(tmp_path):
    data = _compressed(tmp_path, mode="binary")
    bad = tmp_path / "bad.vtu"
    for old, new, match in [
        (b'compressor="vtkZLibDataCompressor"', b'compressor="vtkZStdDataCompressor"',
         "unknown compressor"),
        (b'byte_order="LittleEndian"', b'byte_order="Middle"', "byte_order"),
        (b'format="binary"', b'format="hex"', "format='hex'"),
    ]:
        assert old in data
        bad.write_bytes(data.replace(old, new, 1))
        with pytest.raises(MeshError, match=match):
            check_vtk_xml(bad)
    # a character outside base64 in the first array's header
    m = re.search(rb'format="binary"[^>]*>\s*', data)
    b = bytearray(data)
    b[m.end() + 2] = ord("*")
    bad.write_bytes(bytes(b))
    with pytest.raises(MeshError, match="not valid base64"):
        check_vtk_xml(bad)


def test_forged_appended_offsets_and_uncompressed_counts(tmp_path):
    p = write_vtk_xml(MESH, tmp_path / "m.vtu", compressor=None, data_mode="appended")
    data = p.read_bytes()
    bad = tmp_path / "bad.vtu"
    bad.write_bytes(re.sub(rb'offset="0"', b'offset="99999999"', data, count=1))
    with pytest.raises(MeshError, match="outside the"):
        check_vtk_xml(bad)
    bad.write_bytes(re.sub(rb'offset="0"', b'offset="zero"', data, count=1))
    with pytest.raises(MeshError, match="not an integer"):
        check_vtk_xml(bad)
    # an uncompressed byte count larger than the array's share of the file
    start = data.index(b"_", data.index(b"<AppendedData")) + 1
    b = bytearray(data)
    b[start:start + 8] = struct.pack("<Q", 10 ** 9)
    bad.write_bytes(bytes(b))
    with pytest.raises(MeshError, match="truncated"):
        check_vtk_xml(bad)
    assert load_isolated(bad).kind == "raised"


def test_inline_base64_header_is_decoded(tmp_path):
    """The check reads the same byte count VTK will: the first header word."""
    p = write_vtk_xml(MESH, tmp_path / "m.vtu", compressor=None, data_mode="binary",
                      header_type="UInt64")
    data = p.read_bytes()
    m = re.search(rb'Name="s" format="binary"[^>]*>\s*([A-Za-z0-9+/=]+)', data)
    raw = base64.b64decode(m.group(1))
    assert struct.unpack("<Q", raw[:8])[0] == 8 * MESH.n_points
