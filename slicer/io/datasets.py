"""The dataset registry: the paper's meshes and their companions, by name.

Names: ``spx``, ``bluntfin``, ``comb``, ``post`` (real files, found in a data
directory), ``default`` (the embedded mesh) and ``big`` (a generated mesh of
more than 1M tets for scale tests). Each has a :class:`DatasetInfo` with its
files, checksums, upstream location, counts (as the data README states them),
provenance and licence line, default field, and a default transfer function
and view as ``[transfer]`` / ``[view]`` scene-file tables.

The data directory is the ``data_dir`` argument (``--data-dir``), else
``$SLICER_DATA``, else :data:`USER_DATA_DIR` (where ``slicer datasets fetch``
puts files when neither is set). Its layout is the one of the shared data
directory: ``spx/spx.off``, ``bluntfin/bluntfinxyz.bin``, ...

Counting rule (all datasets): ``TetMesh.n_tets`` counts the tets that are
kept; zero-volume tets are dropped and counted in ``n_degenerate``. Blunt fin
with 5 tets per hex has 187,395 cells, the paper's count: 77 of them have
zero volume (a collapsed grid line), so ``n_tets`` is 187,318 and
``n_degenerate`` 77; ``e_min`` (6.7711e-4) is over the edges of the kept tets,
which excludes the collapsed line's 39 zero-length edges, so the Nyquist count
is finite.
"""

from __future__ import annotations

import copy
import hashlib
import os
import tempfile
import warnings
from dataclasses import dataclass, field as dc_field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import DatasetError
from ..mesh import TetMesh

#: The environment variable that names the data directory (other tools set it).
ENV_VAR = "SLICER_DATA"

#: Where ``fetch`` writes when neither ``data_dir`` nor ``$SLICER_DATA`` is set;
#: also the last place datasets are looked up.
USER_DATA_DIR = Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share") \
    / "slicer" / "data"

#: Refinement factor per axis of the ``big`` mesh (each hex cut into 2 x 2 x 2).
BIG_REFINE = 2

#: The embedded mesh's generator sizes (nr, nt, nz) for ``big`` without data.
BIG_DEFAULT_SIZES = (48, 96, 40)

_VTK_DATA = ("pyvista/vtk-data", "126ee906165a8b2f984f08259a4a2d32cf3b3409")
_GATOR = ("mmmovania/Gator", "f1295067b594761475f147834c8b14cb371af3f7")
_VISTRAILS = ("VisTrails/VisTrails", "b615f53a091813c0d69afdaec0fd50e342d642bd")
_VTK_LICENCE = ("VTK Data. Copyright (c) 1993-2008 Ken Martin, Will Schroeder, Bill Lorensen. "
                "BSD 3-Clause. (pyvista/data DATASETS.toml, entry vtk_data_files; provenance "
                "'inferred': Kitware never published per-file provenance for this material)")


@dataclass(frozen=True)
class DatasetInfo:
    """What the toolkit knows about a dataset.

    Attributes
    ----------
    name : str
    title : str
    files : tuple of str
        Files the reader needs, relative to the data directory; the first is
        the one opened.
    extras : tuple of str
        Companion files (other copies, the original transfer function).
    default_field : str
        The field rendered when none is asked for.
    counts : dict
        Counts as the data README gives them (``n_points``, ``n_cells``,
        ``n_tets``: cells after splitting, ``n_degenerate``, ...).
    provenance : str
        Where the data comes from, as the sources state it.
    licence : str
        The licence/courtesy line, as the sources state it.
    sha256 : dict of str to str
        File -> SHA-256 of the registered copy.
    upstream : dict of str to (str, str, str)
        File -> (GitHub ``owner/repo``, path, commit) it is fetched from.
    transfer : dict
        A ``[transfer]`` scene table: ``range``, ``color_space``, ``colors``,
        ``opacity``, ``unit_distance``.
    view : dict
        A ``[view]`` scene table: ``direction``, ``view_up``, ``azimuth``,
        ``elevation``, ``parallel_scale``.
    slicing : dict
        A ``[slicing]`` scene table (``method``, ``regions``) for the default
        rendering: enough planes that the slab artefacts of 32 are gone.
    reader_options : dict
        Keyword arguments the dataset is read with (``tets_per_hex=5``).
    notes : str
        Caveats (degenerate cells, seams, unusable fields).
    """

    name: str
    title: str
    files: tuple
    default_field: str
    counts: dict
    provenance: str
    licence: str
    transfer: dict
    view: dict
    extras: tuple = ()
    sha256: dict = dc_field(default_factory=dict)
    upstream: dict = dc_field(default_factory=dict)
    slicing: dict = dc_field(default_factory=dict)
    reader_options: dict = dc_field(default_factory=dict)
    notes: str = ""

    def url(self, file) -> str:
        """The raw-download URL of one of the dataset's files."""
        if file not in self.upstream:
            raise DatasetError(f"dataset {self.name!r} has no upstream for {file!r}")
        repo, path, commit = self.upstream[file]
        return f"https://raw.githubusercontent.com/{repo}/{commit}/{path}"

    @property
    def fetchable(self) -> bool:
        return bool(self.files) and all(f in self.upstream for f in self.files)

    def to_dict(self) -> dict:
        """A JSON-ready description."""
        return {"name": self.name, "title": self.title, "files": list(self.files),
                "extras": list(self.extras), "default_field": self.default_field,
                "counts": dict(self.counts), "provenance": self.provenance,
                "licence": self.licence, "transfer": copy.deepcopy(self.transfer),
                "view": copy.deepcopy(self.view), "slicing": dict(self.slicing),
                "notes": self.notes,
                "sha256": dict(self.sha256),
                "upstream": {f: self.url(f) for f in self.upstream}}


def _view(direction, view_up, azimuth=0.0, elevation=0.0, parallel_scale="auto"):
    ps = parallel_scale if parallel_scale == "auto" else float(parallel_scale)
    return {"direction": [float(x) for x in direction], "view_up": [float(x) for x in view_up],
            "azimuth": float(azimuth), "elevation": float(elevation), "parallel_scale": ps}


def _transfer(colors, opacity, unit_distance, color_space="srgb", rng="auto"):
    return {"range": rng, "color_space": color_space,
            "colors": [[float(p), c] for p, c in colors],
            "opacity": [[float(p), float(a)] for p, a in opacity],
            "unit_distance": float(unit_distance)}


# matplotlib's viridis (van der Walt & Smith), its published entries 0, 32, ..., 224
# and 255, stretched over the part of each field's range where the structure is
# (most of each volume sits in a narrow band of the range). On a black background
# the dark low end recedes and the bright high end stands out.
_VIRIDIS9 = ("#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80", "#5ec962",
             "#addc30", "#fde725")


def _viridis(lo, hi):
    """Viridis control points spread over [lo, hi], constant outside it."""
    pts = [(lo + (hi - lo) * i / 8, c) for i, c in enumerate(_VIRIDIS9)]
    if lo > 0:
        pts.insert(0, (0.0, _VIRIDIS9[0]))
    if hi < 1:
        pts.append((1.0, _VIRIDIS9[-1]))
    return pts


# Moreland's cool-warm map ("Diverging Color Maps for Scientific Visualization",
# 2009), entries 0, 8, 16, 24, 32 of his 33-entry table.
_COOLWARM5 = ("#3b4cc0", "#8db0fe", "#dddddd", "#f49a7b", "#b40426")

_REGISTRY = {
    "spx": DatasetInfo(
        name="spx", title="Spx (Super PhoeniX coolant flow)",
        files=("spx/spx.off",), extras=("spx/spx.vtk", "spx/spx.tf", "spx/spx.lmt"),
        default_field="scalars",
        counts={"n_points": 2896, "n_cells": 12936, "n_tets": 12936, "n_degenerate": 0,
                "field_range": [0.0, 2.254], "paper_tets": 12936, "paper_nyquist_regions": 164},
        provenance=("Coolant flow simulation in the Super PhoeniX reactor; the paper credits "
                    "Peter Williams, LLNL (other credit lines: Bruno Notrosso, Electricite de "
                    "France). File: mmmovania/Gator : Gator/datasets/spx.off @ f1295067."),
        licence=("No licence stated: mmmovania/Gator has no licence file; the VisTrails copy "
                 "(spx.vtk) is in a BSD 3-clause repository whose licence does not name it."),
        sha256={
            "spx/spx.off": "c70b7365062739ce6a9dc36975b05787f61f79f50a58a6b8d1ee7abd32d536c6",
            "spx/spx.vtk": "15ac02eeef1ec8cde16e117c244f66924c3303c4ab5e7dbf7c096e4cc43ae10e",
            "spx/spx.tf": "2b4001670ddc1359d926372e7961eacd9894d2788efda42cae8cce5dce7f521f",
            "spx/spx.lmt": "288d49997e9e942d399895714bc1e47e85a73743d520abdf18001667a91fe76c"},
        upstream={
            "spx/spx.off": (_GATOR[0], "Gator/datasets/spx.off", _GATOR[1]),
            "spx/spx.tf": (_GATOR[0], "Gator/datasets/spx.tf", _GATOR[1]),
            "spx/spx.lmt": (_GATOR[0], "Gator/datasets/spx.lmt", _GATOR[1]),
            "spx/spx.vtk": (_VISTRAILS[0], "examples/data/spx.vtk", _VISTRAILS[1])},
        # 95% of the volume has a normalised scalar below 0.28: the bulk is faint
        # and the hot flow around the internal cylinders stands out
        transfer=_transfer(_viridis(0.0, 0.4), [(0.0, 0.04), (0.1, 0.1), (0.3, 0.6), (1.0, 1.0)],
                           unit_distance=1.0),
        view=_view((-1.0, -1.0, -0.5), (0.0, 0.0, 1.0)),
        slicing={"method": "zregion", "regions": 128},
        notes="spx.vtk is the same mesh in float32 (coordinates within 2.4e-7)."),
    "bluntfin": DatasetInfo(
        name="bluntfin", title="Blunt fin (NASA, Hung & Buning)",
        files=("bluntfin/bluntfinxyz.bin", "bluntfin/bluntfinq.bin"),
        default_field="Density",
        counts={"n_points": 40960, "dims": [40, 32, 32], "n_cells": 37479,
                "n_tets": 187395, "n_degenerate": 77, "n_tets_6": 224874,
                "n_degenerate_6": 115, "zero_length_edges": 39, "e_min": 6.7711e-4,
                "paper_tets": 187395},
        provenance=("Blunt fin, courtesy C. M. Hung and P. G. Buning, 1990, NASA (the paper's "
                    "credit). Files: pyvista/vtk-data : Data/bluntfin{xyz,q}.bin @ 126ee906 "
                    "(same blobs as Kitware's VTK test data)."),
        licence=_VTK_LICENCE,
        sha256={
            "bluntfin/bluntfinxyz.bin":
                "b0748b066152c7001d2979245e729da32b44eb6f171b0c49cf6ed0eb84fe0e6a",
            "bluntfin/bluntfinq.bin":
                "1fa8642d08f6bbbda6a7bc95571a06ec26afa8abac556a7330bfc74b60899397"},
        upstream={f"bluntfin/bluntfin{s}.bin": (_VTK_DATA[0], f"Data/bluntfin{s}.bin",
                                                  _VTK_DATA[1]) for s in ("xyz", "q")},
        # free stream near 0.17 of the range (the median); the bow shock in front
        # of the fin's leading edge and the compressed layer along it are denser
        transfer=_transfer(_viridis(0.15, 0.45),
                           [(0.0, 0.01), (0.18, 0.01), (0.22, 0.1), (0.45, 1.0), (1.0, 1.0)],
                           unit_distance=1.0),
        view=_view((0.5, 1.0, -1.0), (0.0, 0.0, 1.0), parallel_scale=11.0),
        slicing={"method": "zregion", "regions": 192},
        reader_options={"tets_per_hex": 5},
        notes=("On the plane k=0, grid points (i, 0) and (i, 1) coincide for i=1..39: 39 "
               "zero-length edges; 77 tets (5/hex; 115 with 6/hex) have zero volume and are "
               "dropped (n_degenerate); e_min is over the kept tets.")),
    "comb": DatasetInfo(
        name="comb", title="Combustor (VTK test data)",
        files=("comb/combxyz.bin", "comb/combq.bin"), default_field="Density",
        counts={"n_points": 47025, "dims": [57, 33, 25], "n_cells": 43008, "n_tets": 215040,
                "n_degenerate": 0, "n_tets_6": 258048},
        provenance=("Combustor from VTK's test data. Files: pyvista/vtk-data : "
                    "Data/comb{xyz,q}.bin @ 126ee906."),
        licence=_VTK_LICENCE,
        sha256={
            "comb/combxyz.bin": "75e20a039c7bfc02d724ef18a411ef27cbf8977926d0f4b0208ca28817e1288f",
            "comb/combq.bin": "a59dfe6faa76d4bc1b82a718636742e1a7220d06da17bb1ee5ab815432f9baea"},
        upstream={f"comb/comb{s}.bin": (_VTK_DATA[0], f"Data/comb{s}.bin", _VTK_DATA[1])
                  for s in ("xyz", "q")},
        transfer=_transfer(_viridis(0.1, 0.8),
                           [(0.0, 0.01), (0.15, 0.01), (0.3, 0.08), (0.6, 0.4), (1.0, 1.0)],
                           unit_distance=1.0),
        view=_view((0.0, -1.0, 0.0), (0.0, 0.0, 1.0), azimuth=-40.0, elevation=25.0),
        slicing={"method": "zregion", "regions": 128},
        reader_options={"tets_per_hex": 5},
        notes=("e0 is 0 at every point, so VTK's Pressure, Temperature, Enthalpy and "
               "StagnationEnergy are <= 0 and meaningless, and PressureCoefficient, "
               "MachNumber, SoundSpeed and Entropy are NaN/inf (left out; requesting one "
               "is an error). Density and VelocityMagnitude are meaningful. VTK's 5-split "
               "leaves 2 inverted tets; they are reoriented.")),
    "post": DatasetInfo(
        name="post", title="Liquid-oxygen post (VTK examples)",
        files=("post/postxyz.bin", "post/postq.bin"), default_field="VelocityMagnitude",
        counts={"n_points": 109744, "n_points_welded": 108300, "dims": [38, 76, 38],
                "n_cells": 102675, "n_tets": 513375, "n_degenerate": 0, "n_tets_6": 616050,
                "seam_points": 1444},
        provenance=("LOX post, imported in April 2019 from Bill Lorensen's lorensen/VTKExamples. "
                    "Files: pyvista/vtk-data : Data/post{xyz,q}.bin @ 126ee906."),
        licence=("VTK Examples, licensed under the Apache License 2.0. (pyvista/data "
                 "DATASETS.toml, entry vtk_examples_files; provenance 'inferred')"),
        sha256={
            "post/postxyz.bin": "578733b095c9a4776ad35c11c0e0f95a563bd7e9da0922045620c09991992da6",
            "post/postq.bin": "25ac2ed16d9df263541f3daa1ddda097210f31ca73b192cbac9d5182c042adfb"},
        upstream={f"post/post{s}.bin": (_VTK_DATA[0], f"Data/post{s}.bin", _VTK_DATA[1])
                  for s in ("xyz", "q")},
        # free stream near 0.8 of the range (white); the wake behind the post is
        # slow (blue), the flow accelerated around it fast (red)
        transfer=_transfer(zip((0.0, 0.6, 0.8, 0.9, 1.0), _COOLWARM5),
                           [(0.0, 0.8), (0.6, 0.15), (0.75, 0.005), (0.85, 0.005), (0.92, 0.4),
                            (1.0, 1.0)], unit_distance=1.0),
        view=_view((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), elevation=-30.0, parallel_scale=17.0),
        slicing={"method": "zregion", "regions": 192},
        reader_options={"tets_per_hex": 5},
        notes=("An O-grid: planes j=0 and j=75 coincide exactly (1,444 points, equal Q "
               "values); the reader welds the seam (108,300 points; weld_seams=False keeps "
               "109,744). IBLANK is 1 or -1 (no holes); -1 marks the seam planes "
               "j=0, 74, 75. Density is 1 everywhere; MachNumber, SoundSpeed and Entropy have NaN at 20 points.")),
    "default": DatasetInfo(
        name="default", title="Embedded default mesh (graded annular sector)",
        files=(), default_field="scalar",
        counts={"n_points": 20825, "n_tets": 110592, "n_degenerate": 0},
        provenance="Generated by slicer.default_mesh.default_mesh() (deterministic).",
        licence="Part of this toolkit (BSD-3-Clause).",
        # cool-warm: the cool bulk stays visible (opacity floor 0.4 per unit), the
        # hot spot and the wall layer glow; the oblique view makes relaxed spacing's
        # ring artefacts visible, which is what the demo is about
        transfer=_transfer(zip((0.0, 0.25, 0.5, 0.75, 1.0), _COOLWARM5),
                           [(0.0, 0.4), (0.2, 1.0), (0.6, 3.0), (1.0, 8.0)], unit_distance=1.0),
        view=_view((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), azimuth=20.0, elevation=-40.0)),
}

_BIG_FROM_BLUNTFIN = {
    "n_points": 313551, "dims": [79, 63, 63], "n_cells": 299832, "n_tets": 1499160,
    "n_degenerate": 306}
_BIG_FROM_DEFAULT = {"n_points": 194873, "n_tets": 1105920, "n_degenerate": 0}


def names() -> tuple:
    """The registered dataset names."""
    return tuple(_REGISTRY) + ("big",)


def get_info(name, data_dir=None) -> DatasetInfo:
    """The :class:`DatasetInfo` of a dataset (a copy: mutate it freely).

    For ``big`` the info says what it is generated from, which depends on
    whether Blunt fin is in the data directory.
    """
    key = _key(name)
    if key == "big":
        return _big_info(_has_bluntfin(data_dir))
    return copy.deepcopy(_REGISTRY[key])


def _key(name):
    key = str(name).strip().lower()
    if key not in names():
        raise DatasetError(f"no such file or dataset: {name!r}; datasets are: "
                           f"{', '.join(names())}")
    return key


def _big_info(from_bluntfin) -> DatasetInfo:
    blunt = _REGISTRY["bluntfin"]
    if from_bluntfin:
        return DatasetInfo(
            name="big", title="big: Blunt fin refined 2 x 2 x 2 (generated)",
            files=blunt.files, default_field="Density", counts=dict(_BIG_FROM_BLUNTFIN),
            provenance=("Generated from Blunt fin: every hex cut into 2 x 2 x 2 by trilinear "
                        "interpolation of the grid and of Q's five arrays (79 x 63 x 63 "
                        "points), derived fields recomputed by VTK, 5 tets per hex. "
                        "Stands in for the paper's Delta wing (1,005,675 tets)."),
            licence=blunt.licence, transfer=copy.deepcopy(blunt.transfer),
            view=copy.deepcopy(blunt.view), slicing=dict(blunt.slicing),
            sha256=dict(blunt.sha256),
            upstream=dict(blunt.upstream), reader_options={"tets_per_hex": 5},
            notes="Refining the collapsed grid line gives 306 zero-volume tets (dropped).")
    d = _REGISTRY["default"]
    nr, nt, nz = BIG_DEFAULT_SIZES
    return DatasetInfo(
        name="big", title="big: the embedded mesh at 2x resolution (generated)",
        files=(), default_field="scalar", counts=dict(_BIG_FROM_DEFAULT),
        provenance=(f"Generated by slicer.default_mesh.default_mesh(nr={nr}, nt={nt}, nz={nz}) "
                    "because Blunt fin is not in the data directory (with it, big is Blunt "
                    "fin refined 2 x 2 x 2)."),
        licence=d.licence, transfer=copy.deepcopy(d.transfer), view=copy.deepcopy(d.view))


# ------------------------------------------------------------ data dir
def data_dirs(data_dir=None) -> list:
    """The directories searched, in order, each as (path, how it was chosen)."""
    if data_dir is not None and str(data_dir) != "":
        return [(Path(data_dir).expanduser(), "given as data_dir / --data-dir")]
    out = []
    env = os.environ.get(ENV_VAR, "")
    if env:
        out.append((Path(env).expanduser(), f"${ENV_VAR}"))
    out.append((USER_DATA_DIR, "the user data directory"))
    return out


def find_files(name, data_dir=None) -> list:
    """Paths of a dataset's files (the first directory that has all of them).

    Raises
    ------
    DatasetError
        Where it looked, and how to get the data.
    """
    info = get_info(name, data_dir)
    tried = []
    for d, how in data_dirs(data_dir):
        paths = [d / f for f in info.files]
        if all(p.is_file() for p in paths):
            return paths
        missing = [str(p) for p in paths if not p.is_file()]
        tried.append(f"{d} ({how}: missing {', '.join(missing)})")
    unset = "" if data_dir or os.environ.get(ENV_VAR) else f" (${ENV_VAR} is not set)"
    raise DatasetError(
        f"dataset {info.name!r} not found{unset}; looked in " + "; ".join(tried)
        + f". Get it with `slicer datasets fetch {info.name}` (downloads from "
        + f"github.com/{next(iter(info.upstream.values()))[0]} and checks the sha256), "
        + f"or point ${ENV_VAR} / --data-dir at a directory that has "
        + ", ".join(info.files))


def is_present(name, data_dir=None) -> bool:
    """Whether a dataset can be loaded (``default`` and ``big`` always can)."""
    info = get_info(name, data_dir)
    if not info.files:
        return True
    try:
        find_files(name, data_dir)
    except DatasetError:
        return False
    return True


def _has_bluntfin(data_dir):
    return is_present("bluntfin", data_dir)


# ---------------------------------------------------------------- load
def load_dataset(name, data_dir=None, field=None, **kwargs) -> TetMesh:
    """Load a registered dataset.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    data_dir : str or path, optional
        Default: ``$SLICER_DATA``, then :data:`USER_DATA_DIR`.
    field : str, optional
        A field that must exist; PLOT3D datasets compute it and put it first
        (a field with NaN values raises the mesh's NaN error). Default: the
        dataset's default field, first.
    **kwargs
        Reader options, e.g. ``tets_per_hex=6`` or ``weld_seams=False``.
    """
    from .off import read_off
    from .plot3d import read_plot3d

    key = _key(name)
    if key == "default":
        if kwargs:
            raise DatasetError(f"options {sorted(kwargs)} do not apply to 'default'")
        from .default_mesh import default_mesh
        mesh = default_mesh()
    elif key == "big":
        mesh = load_big(data_dir, field=field, **kwargs)
    else:
        info = _REGISTRY[key]
        paths = find_files(key, data_dir)
        _verify_once(paths, info)
        if paths[0].suffix == ".off":
            mesh = read_off(paths[0], **kwargs)
        else:
            opts = {**info.reader_options, **kwargs}
            mesh = read_plot3d(paths[0], paths[1], field=field or info.default_field, **opts)
    if field is not None:
        mesh.field(field)
    return mesh


def _verify_once(paths, info):
    for p in paths:
        rel = str(p.relative_to(p.parent.parent)).replace(os.sep, "/")
        want = info.sha256.get(rel)
        if want is None:
            continue
        st = p.stat()
        got = _sha256_cached(str(p.resolve()), st.st_mtime_ns, st.st_size)
        if got != want:
            warnings.warn(f"{p}: differs from the registered copy of {info.name!r} (sha256 "
                          f"{got[:12]}..., expected {want[:12]}...): its counts may differ "
                          "from the documented ones", stacklevel=3)


@lru_cache(maxsize=64)
def _sha256_cached(path, mtime_ns, size):
    return sha256_file(path)


def sha256_file(path) -> str:
    """SHA-256 hex digest of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# ----------------------------------------------------------------- big
def load_big(data_dir=None, field=None, **kwargs) -> TetMesh:
    """The ``big`` mesh (>= 1M tets): Blunt fin refined 2 x 2 x 2 when it is in
    the data directory, else the embedded mesh at 2x resolution.

    Deterministic; generated in a few seconds and cached per process.
    """
    if _has_bluntfin(data_dir):
        xyz, q = find_files("bluntfin", data_dir)
        st = (xyz.stat().st_mtime_ns, q.stat().st_mtime_ns)
        opts = {"tets_per_hex": 5, **kwargs}
        return _big_bluntfin(str(xyz), str(q), st, field or "Density",
                             tuple(sorted(opts.items())))
    if kwargs:
        raise DatasetError(f"options {sorted(kwargs)} do not apply to 'big' without Blunt fin")
    return _big_default()


@lru_cache(maxsize=1)
def _big_default():
    from .default_mesh import default_mesh
    m = default_mesh(*BIG_DEFAULT_SIZES)
    return TetMesh(m.points, m.tets, m.fields, m.n_degenerate, m.dropped_cells, source="big")


@lru_cache(maxsize=2)
def _big_bluntfin(xyz, q, _stamp, field, opts):
    from .plot3d import read_plot3d, read_plot3d_arrays, write_plot3d

    arrays = read_plot3d_arrays(xyz, q)
    dims, values = refine_grid(arrays["layout"].dims,
                               np.concatenate([arrays["xyz"], arrays["q"]], axis=1), BIG_REFINE)
    with tempfile.TemporaryDirectory(prefix="slicer-big-") as tmp:
        gx, gq = Path(tmp) / "bigxyz.bin", Path(tmp) / "bigq.bin"
        write_plot3d(gx, gq, dims, values[:, :3], values[:, 3:], arrays["properties"],
                     precision=8)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the dropped cells are documented
            # uncached: the temporary files must not stay in the reader's cache
            mesh = read_plot3d(gx, gq, field=field, cache=False, **dict(opts))
    return TetMesh(mesh.points, mesh.tets, mesh.fields, mesh.n_degenerate, mesh.dropped_cells,
                   source="big")


def refine_grid(dims, values, factor=2):
    """Refine a structured grid by trilinear interpolation.

    Parameters
    ----------
    dims : (3,) int
        ``(ni, nj, nk)``, ``i`` fastest.
    values : (n, c) float
        Per-point values (coordinates and fields).
    factor : int
        Cells per original cell along each axis.

    Returns
    -------
    dims : (3,) tuple of int
        ``((ni - 1) * factor + 1, ...)``.
    values : (n', c) float64
        Trilinear interpolation of ``values`` at the refined points; original
        points keep their values exactly.
    """
    ni, nj, nk = (int(d) for d in dims)
    v = np.asarray(values, np.float64).reshape(nk, nj, ni, -1)
    for axis in range(3):
        n = v.shape[axis]
        t = np.arange((n - 1) * factor + 1) / factor
        lo = np.minimum(np.floor(t).astype(int), n - 2)
        w = (t - lo).reshape([-1 if a == axis else 1 for a in range(4)])
        v = np.take(v, lo, axis=axis) * (1 - w) + np.take(v, lo + 1, axis=axis) * w
    new = (v.shape[2], v.shape[1], v.shape[0])
    return new, v.reshape(-1, v.shape[-1])


# --------------------------------------------------------------- fetch
def fetch(name, data_dir=None, *, extras=True, progress=True) -> list:
    """Download a dataset from its upstream repository, checking each SHA-256.

    Files already present with the right checksum are kept. Never called by
    the tests.

    Parameters
    ----------
    name : str
    data_dir : str or path, optional
        Default: ``$SLICER_DATA``, else :data:`USER_DATA_DIR`.
    extras : bool
        Also fetch the companion files (e.g. ``spx.vtk``).

    Returns
    -------
    list of Path
        The dataset's files.
    """
    key = _key(name)
    if key == "big":
        key = "bluntfin"  # big is generated from it
    info = _REGISTRY[key]
    if not info.fetchable:
        return []
    root = Path(data_dir) if data_dir else data_dirs(None)[0][0]
    out = []
    for rel in info.files + (info.extras if extras else ()):
        dest = root / rel
        if dest.is_file() and sha256_file(dest) == info.sha256.get(rel):
            out.append(dest)
            continue
        download(info.url(rel), dest, info.sha256.get(rel), progress=progress)
        out.append(dest)
    return out


def download(url, dest, sha256=None, *, progress=True, timeout=60):
    """Download ``url`` to ``dest`` atomically; raise if the SHA-256 differs."""
    import urllib.request

    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=dest.name + ".", suffix=".part")
    h = hashlib.sha256()
    try:
        with os.fdopen(fd, "wb") as out, urllib.request.urlopen(url, timeout=timeout) as resp:
            total = int(resp.headers.get("Content-Length") or 0) or None
            bar = None
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=total, unit="B", unit_scale=True, desc=dest.name, leave=False)
            for chunk in iter(lambda: resp.read(1 << 16), b""):
                out.write(chunk)
                h.update(chunk)
                if bar is not None:
                    bar.update(len(chunk))
            if bar is not None:
                bar.close()
        if sha256 is not None and h.hexdigest() != sha256:
            raise DatasetError(f"{url}: sha256 {h.hexdigest()} differs from the registered "
                               f"{sha256}; the download was discarded")
        os.replace(tmp, dest)
    except DatasetError:
        raise
    except OSError as exc:
        raise DatasetError(f"cannot download {url}: {exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return dest


def load_scene(name, data_dir=None):
    """The dataset's registered scene: its mesh source, view, transfer function,
    image and slicing tables (a :class:`slicer.scene.Scene`; resolve it against
    the mesh with :meth:`~slicer.scene.Scene.make_view` and friends).

    Any name :func:`slicer.io.load_mesh` accepts works; a name the registry
    does not know gives a scene with only its source set.
    """
    from ..scene import Scene
    try:
        info = get_info(name, data_dir)
    except DatasetError:
        return Scene(source=str(name))
    d = {"mesh": {"source": str(name)}}
    for key in ("view", "transfer", "image", "slicing"):
        v = getattr(info, key, None)
        if isinstance(v, dict) and v:
            d[key] = v
    return Scene.from_dict(d)


def describe(data_dir=None) -> list:
    """One dict per dataset: name, title, counts, default field, presence, where."""
    rows = []
    for n in names():
        info = get_info(n, data_dir)
        row = {"name": n, "title": info.title, "default_field": info.default_field,
               "counts": dict(info.counts), "files": list(info.files)}
        if info.files:
            try:
                paths = find_files(n, data_dir)
                row.update(present=True, path=str(paths[0]))
            except DatasetError:
                row.update(present=False, path=None)
        else:
            row.update(present=True, path=None)
        rows.append(row)
    return rows


__all__ = ["DatasetInfo", "ENV_VAR", "load_scene", "USER_DATA_DIR", "names", "get_info", "load_dataset",
           "find_files", "is_present", "data_dirs", "fetch", "download", "describe",
           "refine_grid", "load_big", "sha256_file"]
