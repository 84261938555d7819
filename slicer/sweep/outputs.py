"""A sweep's files: per combination (named by its scene hash) the PNG, the scene
and a record written last; the exact references; the results table and the
contact sheet. Every file is written atomically. Layout: ``docs/sweeps.md``.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from pathlib import Path

import numpy as np

from ..constants import SWEEP_SHEET_MAX
from ..files import atomic_write, json_default
from .spec import format_value

__all__ = ["Outputs", "ROW_COLUMNS"]

#: Columns of results.csv after the key and the varied keys.
ROW_COLUMNS = ("status", "error", "image", "scene", "renderer", "n_planes", "n_triangles",
               "spacing", "seconds_slice", "seconds_upload", "seconds_draw", "seconds_readback",
               "seconds_total", "seconds_lod", "seconds_task", "delta_e_mean", "delta_e_p95",
               "psnr", "ssim", "reference", "worker")


def _sha256(data) -> str:
    return hashlib.sha256(data).hexdigest()


def _write_bytes(path, data):
    with atomic_write(path, Path(path).suffix) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def _write_json(path, obj):
    _write_bytes(path, (json.dumps(obj, indent=1, default=json_default) + "\n").encode())



class Outputs:
    """The output folder of a sweep.

    ``renders/<key>.png``, ``renders/<key>.toml`` (the full scene: ``slicer
    render`` of it gives the same PNG) and ``renders/<key>.json`` (the record:
    the render's JSON, metrics, the PNG's sha256; written last, so its presence
    with a matching PNG means complete); ``references/<key>.npz`` and ``.png``;
    ``results.csv``, ``results.json``, ``sweep.json``, ``contact_sheet.png``.
    """

    def __init__(self, root):
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise NotADirectoryError(f"--out {root}: is a file, not a directory")
        self.renders = self.root / "renders"
        self.references = self.root / "references"
        self.renders.mkdir(parents=True, exist_ok=True)

    def rel(self, path) -> str:
        return Path(path).relative_to(self.root).as_posix()

    # ------------------------------------------------------------ renders
    def paths(self, key):
        return (self.renders / f"{key}.png", self.renders / f"{key}.toml",
                self.renders / f"{key}.json")

    def complete(self, key, need_metrics=False):
        """The record of ``key`` when its outputs are all there and intact, else None."""
        png, toml, rec = self.paths(key)
        try:
            record = json.loads(rec.read_text())
            ok = (record.get("key") == key and toml.is_file()
                  and _sha256(png.read_bytes()) == record.get("image_sha256"))
        except (OSError, ValueError):
            return None
        if not ok or (need_metrics and record.get("metrics") is None):
            return None
        return record

    def write_render(self, combo, result, reference_key=None) -> dict:
        """Write a finished render (PNG, scene, then the record); returns the record."""
        from ..pipeline.scene import Scene
        png, toml, rec = self.paths(combo.key)
        _write_bytes(png, result["png"])
        Scene.from_dict(combo.scene).save(toml)
        record = {"key": combo.key, "image_sha256": _sha256(result["png"]),
                  "render": result["render"], "metrics": result.get("metrics"),
                  "reference": reference_key, "worker": result.get("worker"),
                  "seconds_task": result.get("seconds_task"), "scene": combo.scene}
        _write_json(rec, record)
        return record

    # --------------------------------------------------------- references
    def reference(self, key):
        """A cached reference as :func:`~slicer.sweep.tasks.reference_task` returns
        it, or None."""
        path = self.references / f"{key}.npz"
        try:
            with np.load(path) as z:
                return {"key": key, "rgba": z["rgba"], "error": None,
                        "seconds": float(z["seconds"]), "worker": str(z["worker"]),
                        "cached": True}
        except (OSError, ValueError, KeyError):
            return None

    def write_reference(self, result):
        key = result["key"]
        self.references.mkdir(exist_ok=True)
        if result.get("png"):
            _write_bytes(self.references / f"{key}.png", result["png"])
        buf = io.BytesIO()
        np.savez_compressed(buf, rgba=result["rgba"], seconds=result["seconds"],
                            worker=str(result.get("worker")))
        _write_bytes(self.references / f"{key}.npz", buf.getvalue())

    # --------------------------------------------------------------- rows
    def row(self, combo, status, record=None, error=None) -> dict:
        """One row of the table (results.json's layout)."""
        png, toml, _ = self.paths(combo.key)
        row = {"key": combo.key, "values": dict(combo.values), "status": status,
               "error": error, "image": None, "scene": None, "render": None,
               "metrics": None, "reference": None, "worker": None, "seconds_task": None}
        if record is not None:
            render = dict(record["render"], out=self.rel(png))
            ref = record.get("reference")
            row.update(image=self.rel(png), scene=self.rel(toml), render=render,
                       metrics=record.get("metrics"), worker=record.get("worker"),
                       seconds_task=record.get("seconds_task"),
                       reference=f"references/{ref}.png" if ref else None)
        return row

    def write_table(self, rows, keys):
        """results.json (the rows) and results.csv (flat: one column per varied key)."""
        _write_json(self.root / "results.json", rows)
        flat = [_flat(r, keys) for r in rows]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=["key", *keys, *ROW_COLUMNS], extrasaction="ignore",
                           lineterminator="\n")
        w.writeheader()
        w.writerows(flat)
        _write_bytes(self.root / "results.csv", buf.getvalue().encode())
        return self.root / "results.csv"

    def write_summary(self, summary):
        _write_json(self.root / "sweep.json", summary)

    def contact_sheet(self, rows, keys, path=None):
        """All images in sweep order, each labelled by its varied values (matplotlib)."""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from PIL import Image

        path = Path(path or self.root / "contact_sheet.png")
        shown = rows[:SWEEP_SHEET_MAX]
        n = len(shown)
        # one row per value of the other keys when the fastest varying key has few values
        counts = [len({format_value(r["values"][k]) for r in rows}) for k in keys]
        counts = [c for c in counts if c > 1]
        ncols = counts[-1] if len(counts) > 1 and counts[-1] <= 12 else math.ceil(math.sqrt(n))
        ncols = max(1, min(ncols, n))
        nrows = math.ceil(n / ncols)
        fig, axes = plt.subplots(nrows, ncols, figsize=(2.2 * ncols, 2.5 * nrows),
                                 squeeze=False)
        for ax in axes.ravel():
            ax.set_axis_off()
        for ax, r in zip(axes.ravel(), shown):
            label = "\n".join(f"{k}={format_value(v)}" for k, v in r["values"].items())
            if r["image"]:
                with Image.open(self.root / r["image"]) as im:
                    ax.imshow(np.asarray(im.convert("RGB")), interpolation="nearest")
            else:
                ax.text(0.5, 0.5, "failed", ha="center", va="center", color="#b40426",
                        transform=ax.transAxes)
            ax.set_title(label, fontsize=7)
        if len(rows) > n:
            fig.suptitle(f"the first {n} of {len(rows)} combinations", fontsize=9)
        fig.tight_layout()
        with atomic_write(path, ".png") as tmp:
            fig.savefig(tmp, dpi=100, format="png")
        plt.close(fig)
        return path


def _flat(row, keys) -> dict:
    out = {"key": row["key"], **{k: _cell(row["values"][k]) for k in keys}}
    for k in ("status", "error", "image", "scene", "reference", "worker", "seconds_task"):
        out[k] = row.get(k)
    render = row.get("render") or {}
    for k in ("renderer", "n_planes", "n_triangles"):
        out[k] = render.get(k)
    sp = render.get("spacing")
    out["spacing"] = _cell(sp) if sp is not None else None
    for k, v in (render.get("seconds") or {}).items():
        out[f"seconds_{k}"] = v
    out.update(row.get("metrics") or {})
    return out


def _cell(v):
    """A CSV cell: strings as they are, numbers and lists as JSON (full precision)."""
    return v if isinstance(v, str) else json.dumps(v, separators=(",", ":"))
