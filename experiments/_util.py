"""What the experiments share: a dataset's scene, timing, the machine, the exact
reference (cached), CSV/JSON output and the rewriting of a docs section.

How the numbers are taken: ``docs/performance.md``; the sections written:
``docs/results.md``.
"""

from __future__ import annotations

import csv
import gc
import hashlib
import json
import os
import platform
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import slicer
from slicer.files import atomic_write

from slicer.timing import Timing, timed  # noqa: F401 (the one timing helper, re-exported)

ROOT = Path(__file__).resolve().parents[1]
#: The page every study writes one section of.
RESULTS_MD = ROOT / "docs" / "results.md"
#: Where exact references are cached (by a hash of everything that defines them).
REFERENCE_CACHE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") \
    / "slicer" / "reference"


# ------------------------------------------------------------------ datasets
@dataclass(frozen=True)
class DatasetScene:
    """A dataset with its registered scene resolved against the mesh."""

    scene: slicer.Scene
    mesh: slicer.TetMesh
    view: slicer.View
    tf: slicer.TransferFunction     # its range set

    @property
    def field(self) -> str | None:
        return self.scene.field


def dataset_scene(name, data_dir=None) -> DatasetScene:
    """``name``'s mesh, registered view and transfer function
    (:func:`slicer.datasets.load_scene`); raises :class:`slicer.DatasetError`
    when its files are absent."""
    scene = slicer.datasets.load_scene(name, data_dir)
    mesh = slicer.load_mesh(scene.source, field=scene.field, data_dir=data_dir)
    return DatasetScene(scene, mesh, scene.make_view(mesh), scene.make_tf(mesh))


# ------------------------------------------------------------------ timing
def frame_seconds(render, repeat, *, warmup=1):
    """Stage timings of ``repeat`` frames of ``render()`` (a :class:`RenderResult`
    each) after ``warmup`` frames: the renderer's own ``seconds`` dicts (``slice``,
    ``upload``, ``draw``, ``readback``, ``total``) and the last result."""
    for _ in range(warmup):
        render()
    samples, res = [], None
    for _ in range(max(1, repeat)):
        res = None
        gc.collect()
        res = render()
        samples.append(dict(res.seconds))
    return samples, res


def median_seconds(samples, keys=("slice", "upload", "draw", "readback", "total")) -> dict:
    """Per stage, the median over :func:`frame_seconds` samples."""
    return {k: float(statistics.median(s[k] for s in samples)) for k in keys}


# ------------------------------------------------------------------ machine
def machine_info() -> dict:
    """The machine and software a run measured: CPU, cores, memory, platform,
    library versions, the OpenGL renderer (or why there is none), the git
    revision and the load average."""
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    import psutil
    gl = _gl_info()
    name = gl_renderer_name({"gl": gl})
    if name is None:
        gpu = "none (no OpenGL context)"
    elif name.lower() in ("llvmpipe", "softpipe", "swrast"):
        gpu = f"none: OpenGL is Mesa's {name} (software)"
    else:
        gpu = gl["GL_RENDERER"]
    return {"cpu": cpu, "cores": os.cpu_count(),
            "memory_bytes": int(psutil.virtual_memory().total),
            "platform": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "versions": versions(), "gl": gl, "gpu": gpu,
            "git": git_revision(), "loadavg": list(os.getloadavg())}


def versions() -> dict:
    """Versions of Python and the libraries the numbers depend on."""
    from importlib.metadata import PackageNotFoundError, version
    out = {"python": platform.python_version()}
    for name, dist in (("numpy", "numpy"), ("jax", "jax"), ("moderngl", "moderngl"),
                       ("vtk", "vtk"), ("pyvista", "pyvista"), ("colour", "colour-science")):
        try:
            out[name] = version(dist)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def machine_summary(machine) -> str:
    """One phrase for a :func:`machine_info`: CPU, cores and the OpenGL renderer."""
    gl = gl_renderer_name(machine)
    gl = f"OpenGL {gl}" if gl else "no OpenGL"
    if str(machine.get("gpu", "")).startswith("none"):
        gl += " (no GPU)"
    return f"{machine['cpu']}, {machine['cores']} cores, {gl}"


def machine_line(machine, load_start, load_end) -> str:
    """The sentence a results table starts with: the machine, the load average
    at the start and end of the run, the code and the library versions."""
    versions = ", ".join(f"{k} {v}" for k, v in machine["versions"].items())
    return (f"Machine: {machine_summary(machine)}; load average {load_start:.1f} at the "
            f"start, {load_end:.1f} at the end; code at git {machine.get('git')}; "
            f"versions: {versions}.")


def gl_renderer_name(machine):
    """The OpenGL renderer of a :func:`machine_info` without its details
    (``"llvmpipe"``), or None."""
    r = (machine.get("gl") or {}).get("GL_RENDERER")
    return None if r is None else str(r).split(" (")[0]


def _gl_info() -> dict:
    from slicer.errors import RenderError
    from slicer.renderers.gl import context_info
    try:
        return context_info()
    except RenderError as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}


def git_revision():
    """Short revision of the checkout, flagged when ``slicer/`` has uncommitted changes."""
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=ROOT, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "slicer"],
                               capture_output=True, text=True, cwd=ROOT, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return (rev + (" (slicer/ has uncommitted changes)" if dirty.strip() else "")) or None


def proc_status_bytes(key):
    """A byte count of ``/proc/self/status`` (``VmRSS``, ``VmHWM``, ...); None off Linux.

    ``VmHWM`` is this process's own peak: Linux's ``ru_maxrss`` carries a
    parent's size over ``fork`` + ``exec``.
    """
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


# ------------------------------------------------------------------ reference
def cached_reference(mesh, view, tf, size, *, field=None, name="mesh", cache=REFERENCE_CACHE,
                     use_cache=True, blending="composite", lighting=None):
    """The exact reference image (:func:`slicer.renderers.reference.render_reference`),
    cached on disk under a hash of the mesh (points, tets, the field's values), the
    view, the transfer function and the size.

    Returns a :class:`RenderResult`; ``meta["cached"]`` says whether it was read
    from the cache, ``seconds["total"]`` is the time of the run that computed it.
    """
    from slicer.renderers.reference import render_reference
    from slicer.renderers.result import RenderResult
    h = hashlib.sha256()
    for a in (mesh.points, mesh.tets, mesh.scalar(field)[1]):
        h.update(np.ascontiguousarray(a).tobytes())
    key = {"field": field, "view": view.to_dict(), "tf": tf.to_dict(), "size": list(size)}
    if blending != "composite" or lighting is not None:   # (composite keeps its old key)
        key.update(blending=blending, lighting=None if lighting is None else repr(lighting))
    h.update(json.dumps(key, sort_keys=True, default=float).encode())
    digest = h.hexdigest()[:16]
    path = Path(cache) / f"ref_{name}_{size[0]}x{size[1]}_{digest}.npz"
    if use_cache and path.exists():
        with np.load(path) as z:
            return RenderResult(z["rgba"], seconds={"total": float(z["seconds"])},
                                meta={"renderer": "reference", "cached": True,
                                      "stats": json.loads(str(z["stats"]))})
    r = render_reference(mesh, view, tf, size, field=field, progress=sys.stderr.isatty(),
                         blending=blending, lighting=lighting)
    with atomic_write(path, ".npz") as tmp:
        np.savez_compressed(tmp, rgba=r.rgba, seconds=r.seconds["total"],
                            stats=json.dumps(r.meta["stats"], default=json_default))
    return RenderResult(r.rgba, r.background, r.seconds, r.n_planes, r.n_triangles,
                        dict(r.meta, cached=False))


# ------------------------------------------------------------------ outputs
def json_default(o):
    """``json.dump(..., default=json_default)``: NumPy scalars and arrays as plain
    numbers and lists; anything else as its ``str``."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def report(args, argv, name, run, markdown, rows_key, doc, section):
    """The ``main`` of a benchmark with ``--quick``, ``--out``, ``--from-json`` and
    ``--update-docs``: ``run(args)`` (or the saved JSON), ``<name>.json`` and the
    CSV of ``res[rows_key]`` under ``args.out``, the Markdown printed and, with
    ``--update-docs``, pasted into ``section`` of ``doc``. Returns 0."""
    command = f"python -m experiments.{name} " + " ".join(sys.argv[1:] if argv is None
                                                         else argv)
    stem = f"{name}_quick" if args.quick else name
    if args.from_json:
        res = json.loads((args.out / f"{stem}.json").read_text())
    else:
        res = dict(run(args), command=command.strip())
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / f"{stem}.json").write_text(json.dumps(res, indent=1, default=json_default))
        write_csv(args.out / f"{stem}.csv", res[rows_key])
    md = markdown(res, res.get("command", f"python -m experiments.{name}"))
    print(md)
    if args.update_docs:
        update_section(doc, section, md, load=res.get("load"),
                       raw=[args.out / f"{stem}.json", args.out / f"{stem}.csv"],
                       allow_loaded=getattr(args, "allow_loaded", False))
    return 0


def write_csv(path, rows, columns=None):
    """Write dict rows; ``columns`` default: every key, in order of first appearance."""
    if columns is None:
        columns = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return path


def _markers(marker):
    """(begin, end) comment lines of a marker name or pair; None for a heading."""
    if isinstance(marker, tuple):
        return marker
    if marker.startswith("#"):
        return None
    return f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->"


#: In a heading's section, what follows a line holding this is hand-written and kept.
KEPT = "(kept by --update-docs)"


def _span(text, marker, where):
    """(start, end) of the generated part of ``marker``'s section in ``text``."""
    pair = _markers(marker)
    if pair is not None:
        begin, end = pair
        if begin not in text or end not in text:
            raise SystemExit(f"{where}: no section marked {begin} ... {end}")
        return text.index(begin) + len(begin), text.index(end)
    if not text.startswith(marker + "\n"):
        start = text.find("\n" + marker + "\n")
        if start < 0:
            return None
        start += 1
    else:
        start = 0
    level = marker.split(" ", 1)[0]
    nxt = text.find(f"\n{level} ", start + len(marker))
    end = len(text) if nxt < 0 else nxt + 1
    keep = text.find(KEPT, start, end)
    if keep >= 0:
        end = text.rfind("\n", start, keep) + 1
    return start, end


def read_section(path, marker) -> str | None:
    """The generated part of a section (see :func:`update_section`), or None."""
    text = Path(path).read_text(encoding="utf-8")
    span = _span(text, marker, path)
    if span is None:
        return None
    part = text[span[0]:span[1]]
    return part[1:] if _markers(marker) is not None and part.startswith("\n") else part


#: ``--update-docs`` refuses to write figures measured at a higher 1-minute load average
#: (2 cores: above 1.5 the figures are another job's as much as ours); overridden by
#: ``update_section(..., allow_loaded=True)`` (an experiment's ``--allow-loaded``), by
#: ``--allow-loaded`` on the command line or by ``SLICER_ALLOW_LOADED=1``, and the
#: section then says so.
MAX_LOAD = float(os.environ.get("SLICER_DOCS_MAX_LOAD", "1.5"))

#: What marks the provenance line :func:`update_section` appends.
STAMP = "<sub>Generated at git "


#: Largest raw result shipped with the docs (bytes); larger ones stay in experiments/results.
MAX_RAW_BYTES = 2 * 2**20


def _ship(doc, raw):
    """Copy raw results next to ``doc`` (``docs/data/``); return their relative links."""
    import shutil
    links = []
    dest = Path(doc).parent / "data"
    for f in map(Path, raw):
        if f.is_file() and f.stat().st_size <= MAX_RAW_BYTES:
            dest.mkdir(exist_ok=True)
            shutil.copyfile(f, dest / f.name)
            links.append(f"[{f.name}](data/{f.name})")
    return links


def loaded_allowed(allow_loaded=False) -> bool:
    """Whether a section measured above :data:`MAX_LOAD` may be written: asked for
    (``allow_loaded``), ``--allow-loaded`` on the command line, or
    ``SLICER_ALLOW_LOADED=1``."""
    return bool(allow_loaded) or os.environ.get("SLICER_ALLOW_LOADED") == "1" \
        or "--allow-loaded" in sys.argv


def refuse_loaded(path, load, allow_loaded=False) -> bool:
    """Whether ``load`` (1-minute first) is above :data:`MAX_LOAD`; exits with one
    line naming ``path`` when it is and that is not :func:`loaded_allowed`. A
    benchmark whose own processes load both cores passes the load before its run."""
    load = tuple(float(x) for x in np.atleast_1d(load))
    loaded = load[0] > MAX_LOAD
    if loaded and not loaded_allowed(allow_loaded):
        raise SystemExit(f"{path}: not updated: measured at load average {load[0]:.2f} > "
                         f"{MAX_LOAD} (rerun on a quieter machine, or pass --allow-loaded / "
                         "SLICER_ALLOW_LOADED=1 to write it marked as loaded)")
    return loaded


def _stamped(text, path, load, links=(), allow_loaded=False):
    """``text`` with one provenance line (git revision, load average, date) appended,
    after refusing a loaded measurement unless :func:`loaded_allowed`."""
    import time
    if load is None:
        load = os.getloadavg()
    load = tuple(float(x) for x in np.atleast_1d(load))
    loaded = refuse_loaded(path, load, allow_loaded)
    lines = [ln for ln in text.rstrip("\n").split("\n") if not ln.startswith(STAMP)]
    note = (f" **Measured on a loaded machine** (above {MAX_LOAD}): compare ratios within "
            "a run, not absolute times." if loaded else "")
    lines += ["", f"{STAMP}{git_revision() or 'unknown'}, load average "
              f"{' / '.join(f'{x:.2f}' for x in load)} (1/5/15 min), "
              f"{time.strftime('%Y-%m-%d')}.{note}"
              + (f" Raw data: {', '.join(links)}." if links else "") + "</sub>"]
    return "\n".join(lines) + "\n"


def update_section(path, marker, text, *, load=None, stamp=True, raw=(), allow_loaded=False):
    """Replace the generated part of one section of a Markdown file.

    Parameters
    ----------
    path : str or path
    marker : str or (str, str)
        A name (``"bench"``: the lines between ``<!-- bench:begin -->`` and
        ``<!-- bench:end -->``), a pair of such comment lines, or a heading
        (``"## Levels of detail"``: from the heading to the next heading of its
        level, or to a comment holding :data:`KEPT`, whose hand-written text is
        kept; a missing section is appended).
    text : str
        Between markers: written after a line break, as it is. A heading's
        section: ``text`` starts with the heading and is followed by one blank line.
    load : float or (3,) float, optional
        The load average the figures were measured at (default: now's). Above
        :data:`MAX_LOAD` the section is refused unless ``allow_loaded`` (or
        ``--allow-loaded`` on the command line, or ``SLICER_ALLOW_LOADED=1``);
        it is then written marked as loaded.
    stamp : bool
        Append the provenance line (:data:`STAMP`: git revision, load, date),
        replacing the section's earlier one; False writes ``text`` as it is.
    raw : paths
        The run's raw results (small JSON/CSV): copied to ``docs/data/`` beside
        the document, and linked from the provenance line, so that a reader can replot.
    allow_loaded : bool
        Write a section measured above :data:`MAX_LOAD` (an experiment's
        ``--allow-loaded``), marked so, without touching the environment.
    """
    if stamp:
        text = _stamped(text, path, load, _ship(path, raw), allow_loaded)
    old = Path(path).read_text(encoding="utf-8")
    span = _span(old, marker, path)
    if _markers(marker) is not None:
        new = old[:span[0]] + "\n" + text + old[span[1]:]
    elif span is None:
        new = old.rstrip("\n") + "\n\n" + text.rstrip("\n") + "\n"
    else:
        new = old[:span[0]] + text.rstrip("\n") + "\n\n" + old[span[1]:]
    with atomic_write(path) as tmp:
        Path(tmp).write_text(new, encoding="utf-8")
