"""The registry table of :mod:`slicer.io.datasets`: what the toolkit knows about
each dataset (files, checksums, upstream, counts, provenance, licence, default
view and transfer function). See ``docs/datasets.md``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field as dc_field

from ..errors import DatasetError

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
# the dark low end recedes and the bright high end stands out. Literal, as a scene file
# would hold them; tests/io/test_datasets.py checks them against matplotlib.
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

REGISTRY = {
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
    "default-series": DatasetInfo(
        name="default-series", title="The embedded mesh with a travelling field (50 steps)",
        files=(), default_field="scalar",
        counts={"n_points": 20825, "n_tets": 110592, "n_degenerate": 0, "n_steps": 50,
                "dt": 0.1},
        provenance=("Generated by slicer.io.default_series.default_series() (deterministic, "
                    "analytic; each step computed when it is read)."),
        licence="Part of this toolkit (BSD-3-Clause).",
        transfer=_transfer(zip((0.0, 0.25, 0.5, 0.75, 1.0), _COOLWARM5),
                           [(0.0, 0.4), (0.2, 1.0), (0.6, 3.0), (1.0, 8.0)], unit_distance=1.0),
        view=_view((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), azimuth=20.0, elevation=-40.0),
        notes="A time series: slicer.load_series('default-series'); load_mesh gives step 0."),
}

BIG_FROM_BLUNTFIN = {
    "n_points": 313551, "dims": [79, 63, 63], "n_cells": 299832, "n_tets": 1499160,
    "n_degenerate": 306}
BIG_FROM_DEFAULT = {"n_points": 194873, "n_tets": 1105920, "n_degenerate": 0}

# ``quake`` / ``quake-small`` (slicer.io.quake): generated into a store under $SLICER_CACHE
QUAKE_COUNTS = {"n_points": 11820388, "n_tets": 69171408, "n_degenerate": 0, "n_steps": 800,
                "paper_points": 11800639, "paper_tets": 69448288}
QUAKE_SMALL_COUNTS = {"n_points": 193960, "n_tets": 1092114, "n_degenerate": 0, "n_steps": 800}
#: The quake scene: the speed's structure sits in the lowest few percent of its range
#: over every step (the hypocentre's pulse sets the top), so the colours and the
#: opacity rise over the first 8%.
QUAKE_TRANSFER = _transfer(_viridis(0.0, 0.08),
                           [(0.0, 0.0), (0.002, 0.0), (0.01, 0.4), (0.08, 2.0), (1.0, 6.0)],
                           unit_distance=5.0)
QUAKE_VIEW = _view((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), azimuth=30.0, elevation=30.0)

# ``huge`` (slicer.io.huge): generated, >= 10^8 tets, for the scale figures
HUGE_COUNTS = {"n_points": 20240901, "dims": [201, 501, 201], "n_cells": 20000000,
               "n_tets": 100000000, "n_degenerate": 0}
