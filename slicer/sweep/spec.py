"""Sweep specifications: ``--vary KEY=V1,V2,...`` / ``KEY=a:b:step`` over dotted
scene keys, checked and expanded into one full scene per combination.

A key is any ``table.key`` of the scene layout (:mod:`slicer.pipeline.scene`): a value is
set in the scene's table and the scene is parsed again, so a key the scene
learns later is a sweep key without a change here. A key is refused when the
scene parser does not know it or drops it, a value when the parser refuses it.
Usage: ``docs/sweeps.md``.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import tomllib
import warnings
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation

from ..constants import SWEEP_HASH_DIGITS, SWEEP_MAX_TASKS
from ..errors import SceneError, SlicerError, SweepError

__all__ = ["Combination", "SweepSpec", "parse_vary", "parse_values", "build_sweep",
           "scene_hash", "reference_scene"]

#: Keys of a table that exclude each other: setting one drops the others (as
#: :meth:`Scene.override` does).
EXCLUSIVE = {"slicing": ("regions", "spacing", "bounds")}
#: Tables the exact reference does not depend on (how the volume is sliced and
#: composited); ``slicing.clip`` is kept: the reference is clipped too.
NOT_IN_REFERENCE = ("lod", "render")


@dataclass(frozen=True)
class Combination:
    """One task of a sweep: its varied values, its full scene and that scene's hash."""

    values: dict          # dotted key -> value, in the order of the --vary options
    scene: dict           # the full scene layout (Scene.to_dict())
    key: str              # scene_hash(scene, renderer): names the outputs

    def label(self) -> str:
        return ", ".join(f"{k}={format_value(v)}" for k, v in self.values.items())


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep: the scene argument, the varied keys and their values, and
    every combination (Cartesian product, the last key varying fastest)."""

    source: str
    vary: tuple           # ((key, (values...)), ...)
    renderer: str
    combinations: tuple   # (Combination, ...)

    @property
    def keys(self) -> tuple:
        return tuple(k for k, _ in self.vary)


# ------------------------------------------------------------------ parsing
def parse_vary(text) -> tuple[str, tuple]:
    """``"KEY=V1,V2,..."`` or ``"KEY=a:b[:step]"`` -> (key, values).

    Values are TOML literals where they parse as one (``32``, ``0.5``, ``true``,
    ``[0, 0, -1]``, ``"x"``), else strings (``nyquist``, ``spx``, ``64x64``).
    A range ``a:b:step`` runs from ``a`` to ``b`` inclusive (decimal steps are
    exact: ``0:1:0.1`` gives 0.1, not 0.30000000000000004); ``a:b`` steps by 1;
    all-integer bounds and step give integers.
    """
    key, sep, rest = str(text).partition("=")
    key = key.strip()
    if not sep or not key:
        raise SweepError(f"--vary wants KEY=V1,V2,... or KEY=a:b:step, got {text!r}")
    parts = key.split(".")
    if len(parts) < 2 or not all(p.strip() for p in parts):
        raise SweepError(f"--vary {key}: a key is a dotted scene key such as view.azimuth")
    rest = rest.strip()
    if not rest:
        raise SweepError(f"--vary {key}: no values given")
    if _is_range(rest):
        values = _expand_range(key, rest)
    else:
        values = parse_values(key, rest)
    return key, values


def parse_values(key, text) -> tuple:
    """Comma-separated values (commas inside brackets or quotes do not split)."""
    tokens, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            tokens.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    tokens.append("".join(cur))
    if depth or quote:
        raise SweepError(f"--vary {key}: unbalanced brackets or quotes in {text!r}")
    tokens = [t.strip() for t in tokens]
    if any(not t for t in tokens):
        raise SweepError(f"--vary {key}: an empty value in {text!r}")
    return tuple(_literal(t) for t in tokens)


def _literal(token):
    try:
        return tomllib.loads(f"v = {token}")["v"]
    except tomllib.TOMLDecodeError:
        return token


def _is_range(text):
    parts = text.split(":")
    return len(parts) in (2, 3) and all(_decimal(p) is not None for p in parts)


def _decimal(text):
    try:
        d = Decimal(text.strip())
    except InvalidOperation:
        return None
    return d if d.is_finite() else None


def _expand_range(key, text) -> tuple:
    parts = [_decimal(p) for p in text.split(":")]
    a, b = parts[0], parts[1]
    step = parts[2] if len(parts) == 3 else Decimal(1)
    if step == 0:
        raise SweepError(f"--vary {key}={text}: the step must not be 0")
    n = math.floor((b - a) / step) + 1
    if n < 1:
        raise SweepError(f"--vary {key}={text}: empty range (from {a} to {b} by {step})")
    if n > SWEEP_MAX_TASKS:
        raise SweepError(f"--vary {key}={text}: {n:,} values, more than a sweep may have "
                         f"({SWEEP_MAX_TASKS:,})")
    integer = all(p == p.to_integral_value() and "." not in s and "e" not in s.lower()
                  for p, s in zip(parts, text.split(":")))
    conv = int if integer else float
    return tuple(conv(a + i * step) for i in range(n))


def format_value(v) -> str:
    """A value as written on a label or in a CSV cell."""
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, separators=(",", ":"))
    return str(v)


# ------------------------------------------------------------------ scenes
def base_scene(source):
    """The scene the command line names, before any dataset defaults: a ``.toml``
    file's own entries, else a bare scene of a dataset name or a mesh path."""
    from ..pipeline.scene import Scene
    src = os.fspath(source)
    if src.lower().endswith(".toml"):
        if not os.path.isfile(src):
            raise SweepError(f"no such scene file: {src}")
        scene = Scene.load(src)
        return Scene.from_dict(dict(scene.to_dict(), mesh=dict(
            scene.to_dict()["mesh"], source=_source(scene.source))))
    return Scene(source=_source(src))


def _source(src):
    """Dataset names stay names; an existing mesh path is made absolute (workers
    may run elsewhere: a path must be one they can open)."""
    from ..io import datasets
    if src not in datasets.names() and os.path.exists(src):
        return os.path.abspath(src)
    return src


def _defaults(base, source, data_dir):
    """``base`` with ``source`` and that dataset's registered defaults, as a dict."""
    from ..pipeline.scene import load_scene
    from ..pipeline.scene import Scene
    d = base.to_dict()
    d["mesh"] = dict(d.get("mesh", {}), source=source)
    scene = Scene.from_dict(d).with_defaults(load_scene(source, data_dir))
    return scene.to_dict()


def set_key(d, key, value):
    """Set the dotted ``key`` of a scene layout dict in place."""
    *tables, name = key.split(".")
    node = d
    for t in tables:
        nxt = node.get(t)
        if nxt is None:
            nxt = node[t] = {}
        elif not isinstance(nxt, dict):
            raise SweepError(f"--vary {key}: [{t}] is not a table")
        node = nxt
    for other in EXCLUSIVE.get(".".join(tables), ()):
        if other != name:
            node.pop(other, None)
    node[name] = value


def get_key(d, key):
    node = d
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def parse_scene(d, what):
    """``Scene.from_dict(d)`` with its warnings (unknown tables and keys) as errors."""
    from ..pipeline.scene import Scene
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return Scene.from_dict(d)
        except Warning as w:  # "ignoring unknown keys in [view]: azimut"
            msg = str(w)
            raise SweepError(f"{what}: {msg.removeprefix('ignoring ')}") from None
        except (SlicerError, TypeError, ValueError) as exc:
            raise SweepError(f"{what}: {exc}") from None


def scene_hash(scene_dict, renderer) -> str:
    """The hash of a full scene and the renderer: the name of a combination's outputs."""
    text = json.dumps({"scene": scene_dict, "renderer": renderer}, sort_keys=True,
                      separators=(",", ":"), default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:SWEEP_HASH_DIGITS]


def reference_scene(scene_dict) -> dict:
    """What the exact reference of a scene depends on: the scene without the
    slicing (but its clip), the LoD and the compositing tables."""
    d = {k: copy.deepcopy(v) for k, v in scene_dict.items() if k not in NOT_IN_REFERENCE}
    clip = (d.pop("slicing", None) or {}).get("clip")
    if clip is not None:
        d["slicing"] = {"clip": clip}
    return d


# ------------------------------------------------------------------ building
def build_sweep(source, vary, *, renderer="gl", data_dir=None) -> SweepSpec:
    """Check a sweep and expand it into its combinations, before any task runs.

    Parameters
    ----------
    source : str
        A dataset name, a mesh path or a ``.toml`` scene file.
    vary : sequence of str or of (key, values)
        ``--vary`` texts (:func:`parse_vary`) or already parsed pairs.
    renderer : {"gl", "software"}
    data_dir : str, optional
        Only for the dataset registry (which needs no files).

    Raises
    ------
    SweepError
        An unknown key, a key given twice, an empty range, a repeated value, a
        value the scene refuses, or more than ``SWEEP_MAX_TASKS`` combinations.
    """
    from ..constants import RENDERERS
    if renderer not in RENDERERS:
        raise SweepError(f"renderer must be one of {', '.join(RENDERERS)}, got {renderer!r}")
    pairs = [parse_vary(v) if isinstance(v, str) else (str(v[0]), tuple(v[1])) for v in vary]
    if not pairs:
        raise SweepError("nothing to vary: give at least one --vary KEY=V1,V2,...")
    seen = set()
    for key, values in pairs:
        if key in seen:
            raise SweepError(f"--vary {key} is given twice; list all its values in one option")
        seen.add(key)
        if not values:
            raise SweepError(f"--vary {key}: no values")
    n = math.prod(len(v) for _, v in pairs)
    if n > SWEEP_MAX_TASKS:
        raise SweepError(f"{n:,} combinations, more than a sweep may have ({SWEEP_MAX_TASKS:,})")
    try:
        base = base_scene(source)
    except SceneError as exc:
        raise SweepError(str(exc)) from None
    pairs = [(k, tuple(_source(str(x)) for x in v) if k == "mesh.source" else v)
             for k, v in pairs]
    defaults = {}

    def full(values):
        src = str(values.get("mesh.source", base.source))
        if src not in defaults:
            defaults[src] = _defaults(base, src, data_dir)
        d = copy.deepcopy(defaults[src])
        for k, v in values.items():
            set_key(d, k, v)
        return d

    # each key's values alone first: the error names the key and the value
    for key, values in pairs:
        for v in values:
            d = full({key: v})
            scene = parse_scene(d, f"--vary {key}={format_value(v)}")
            if get_key(scene.to_dict(), key) is None and v != "auto":
                raise SweepError(f"--vary {key}: not a key the scene keeps (see the scene "
                                 "layout in docs/sweeps.md)")
    combos, by_key = [], {}
    keys = [k for k, _ in pairs]
    for vals in itertools.product(*(v for _, v in pairs)):
        values = dict(zip(keys, vals))
        label = ", ".join(f"{k}={format_value(v)}" for k, v in values.items())
        scene = parse_scene(full(values), f"combination {label}").to_dict()
        key = scene_hash(scene, renderer)
        if key in by_key:
            raise SweepError(f"combinations {by_key[key].label()} and {label} give the same "
                             "scene; list each value once")
        by_key[key] = c = Combination(values, scene, key)
        combos.append(c)
    return SweepSpec(os.fspath(source), tuple(pairs), renderer, tuple(combos))
