"""What the CLI fuzzer draws (``experiments/fuzz_cli.py``): the subcommands and
options read from the parser, pools of values by an option's type, choices and
name, likely-valid values for the "tame" half, and random scene files."""

from __future__ import annotations

import argparse
import re

_NUMERIC = re.compile(r"-?[0-9.]+")

# ------------------------------------------------------------------ pools
NUMBERS = ["0", "1", "2", "3", "-1", "0.5", "0.25", "1e-3", "30", "-45", "nan", "NaN", "inf",
           "-inf", "1e309", "1e-320", "2147483648", "99999999999999999999", "1_0", "\u0661\u0662",
           "", "x", "0x10", "+3", "1e3", " 4 ", "--", "-0", "9" * 400, "1" + "0" * 30]
SIZES = ["8x8", "6x4", "1x1", "5", "12X7", "0x0", "-5x5", "axb", "8x", "5x5x5", "", "1_0x4",
         "\u0661\u0662x4", "99999x99999", "16385x1", "3.5x4", "8*8", "+3x4"]
COLORS = ["#ffffff", "#000", "white", "steelblue", "0.1,0.2,0.3", "1,1,1", "2,0,0", "nan,0,0",
          "0,0", "#zzzzzz", "", "notacolour", "-1,0,0", "0, 0.5 ,1"]
LEVELS = ["0", "0.5", "0.9", "high", "LOW", "lowest", "full", "1", "1.5", "-0.1", "nan",
          "bogus", "hihg", "", "0,0.5", "0.5,high", "0.5,2", ",", "0.95,medium,0"]
FIELDS = ["scalar", "radius", "s", "Density", "nope", "", "MachNumber"]
PRESETS = ["viridis", "cividis", "coolwarm", "grayscale", "rainbow", "nope", ""]
NAMES = ["default", "spx", "nosuch", "", "big"]
STRINGS = NUMBERS[:6] + SIZES[:3] + COLORS[:3] + ["", "x", "default", "--json", "-"]

# scene-file values (TOML types) and keys
TOML_VALUES = [0, 1, 2, -1, 1.5, 0.3, 30.0, float("nan"), float("inf"), -float("inf"), 1e300,
               True, False, "auto", "nyquist", "x", "", "#ff0000", "zregion", "yagel", "oklab",
               "exponential", "vtk-image", "viridis", "8x8", [0.0, 0.0, -1.0], [0, 1, 0],
               [1], [], ["a", "b"], [8, 8], [6, 4], [0.1, 0.2], [[0.0, "#ffffff"], [1.0, "red"]],
               [[0.0, 0.0], [1.0, 0.5]], [[0.0, "#fff"]], {"a": 1}, [0.0, 0.5, 1.0]]
EXTRA_KEYS = ["azimut", "zoom", "colour", "regoins", "view_angle", "projection", "x"]


#: How often a subcommand is drawn, relative to the others' 4: ``demo`` always slices the
#: embedded mesh at the Nyquist spacing (seconds a run), so it is drawn a quarter as often.
WEIGHTS = {("demo",): 1, ("sweep",): 1}


# --------------------------------------------------------------- parser
def subcommands(parser=None):
    """``[(path, subparser)]`` of every (nested) subcommand (``(("datasets", "fetch"), p)``)."""
    from slicer.cli import build_parser
    parser = parser or build_parser()
    out = []

    def walk(p, path):
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if path:
            out.append((tuple(path), p))
        for a in subs:
            for name, child in a.choices.items():
                walk(child, path + [name])
    walk(parser, [])
    return out


def options(p):
    """(positionals, optionals) actions of a subparser (help and nested subcommands left out)."""
    acts = [a for a in p._actions if not isinstance(a, (argparse._HelpAction,
                                                        argparse._SubParsersAction))]
    # --debug shows tracebacks on purpose: it is the developers' switch, not fuzzed
    return ([a for a in acts if not a.option_strings],
            [a for a in acts if a.option_strings and a.dest != "debug"])


MESHES = ["{ws}/in/tiny.off", "{ws}/in/tiny.off", "{ws}/in/tiny.vtu", "{ws}/in/scene.toml",
          "{ws}/in/scene.toml", "{ws}/in/scene.toml", "spx", "nosuch",
          "{ws}/in/missing.vtu", "{ws}/in/folder.off", "/dev/null", "{ws}/in/pipe.vtk",
          "{ws}/in/empty.off", "{ws}/in/garbage.vtu", "{ws}/in/notes.txt", "{ws}/in/bad.toml",
          "{ws}/in/noext", "", "{ws}/in/missing.toml", "{ws}/in"]
IMAGES = ["{ws}/in/a.png", "{ws}/in/a.png", "{ws}/in/b.png", "{ws}/in/small.png",
          "{ws}/out/existing.png", "{ws}/in/missing.png", "{ws}/in/tiny.off", "/dev/null",
          "{ws}/in", "{ws}/in/pipe.vtk", "{ws}/in/empty.off", ""]
OUTPUTS = ["{ws}/out/a.png", "{ws}/out/new/b.png", "{ws}/out/x.toml", "{ws}/out/s.npz",
           "{ws}/out/r.npy", "{ws}/out/existing.png", "{ws}/out/adir", "{ws}/out/afile/x.png",
           "{ws}/out/" + "n" * 300 + ".png", "", "{ws}/out/lod", "{ws}/out/afile",
           "{ws}/out/adir/"]
VARY = ["view.azimuth=0,30", "slicing.regions=2,4", "image.size=8x8", "view.elevation=0:30:15",
        "view.azimut=0", "veiw.azimuth=0", "view.azimuth=nan", "view.azimuth=abc",
        "slicing.regions=0", "lod.level=0.5,low", "lod.level=1.5", "x", "=", "view.azimuth=",
        "view.azimuth=0:999999:1", "mesh.source=spx,default", "transfer.unit_distance=0,1"]
DIRS = ["{ws}/in", "{ws}/out/adir", "{ws}/in/missing", "{ws}/out/afile", "", "/dev/null"]
OUTPUT_DESTS = {"out", "save_scene", "heatmap", "save_npy"}


def values_for(action):
    """The pool of command-line values for an option or positional."""
    name = getattr(action.type, "__name__", "")
    dest = action.dest
    if action.choices is not None and not isinstance(action.choices, dict):
        return [str(c) for c in action.choices] * 3 + ["bogus", ""]
    if dest in OUTPUT_DESTS:
        return OUTPUTS
    if dest in ("mesh", "scene"):
        return MESHES
    if dest == "vary":
        return VARY
    if dest == "scheduler":
        return ["local", "local", "x", ""]  # a real address would wait 20 s for no one
    if dest == "workers":
        return ["0", "0", "0", "-1", "x", "1"]  # 1: a LocalCluster of one process
    if dest in ("reference", "test"):
        return IMAGES
    if dest == "data_dir":
        return DIRS
    if dest == "size":
        return SIZES
    if "background" in dest:
        return COLORS
    if name == "level" or dest in ("lod", "levels"):
        return LEVELS
    if dest == "field":
        return FIELDS
    if dest == "preset":
        return PRESETS
    if dest == "name":
        return NAMES
    if name in ("number", "integer", "float", "int"):
        return NUMBERS
    if name == "numbers":
        return NUMBERS + ["0,30,60", "1,nan", "1,,2", ",", "0, 45"]
    return STRINGS


#: Values that are valid for most options of their kind (the "tame" draws).
VALID = {"mesh": ["{ws}/in/tiny.off", "{ws}/in/tiny.vtu", "{ws}/in/scene.toml", "spx"],
         "images": ["{ws}/in/a.png", "{ws}/in/b.png", "{ws}/out/existing.png"],
         "outputs": ["{ws}/out/a.png", "{ws}/out/new/b.png", "{ws}/out/x.toml",
                     "{ws}/out/s.npz", "{ws}/out/r.npy", "{ws}/out/existing.png",
                     "{ws}/out/lod"],
         "size": ["8x8", "6x4", "5", "12X7"], "background": ["#ffffff", "steelblue", "0,0.5,1"],
         "level": ["0", "0.5", "high", "0,0.5"], "field": ["scalar", "s"],
         "preset": ["viridis", "coolwarm"], "data_dir": ["{ws}/in"],
         "name": ["default", "nosuch"],
         "vary": ["view.azimuth=0,30", "slicing.regions=2,4", "view.elevation=0:30:15"]}
NUMBER_CANDIDATES = ["1", "2", "3", "8", "0.5", "0.25", "30", "-45", "0", "1.5", "0,30"]


def valid_values(action):
    """Values likely to be accepted: the choices, the valid pools, or the number
    candidates the option's own ``type`` accepts (so new options get in-range values)."""

    if action.choices is not None and not isinstance(action.choices, dict):
        return [str(c) for c in action.choices]
    pool = values_for(action)
    kind = {id(MESHES): "mesh", id(IMAGES): "images", id(OUTPUTS): "outputs", id(SIZES): "size",
            id(COLORS): "background", id(LEVELS): "level", id(FIELDS): "field",
            id(PRESETS): "preset", id(DIRS): "data_dir", id(NAMES): "name",
            id(VARY): "vary"}.get(id(pool))
    if kind:
        return VALID[kind]
    out = []
    for text in NUMBER_CANDIDATES:
        try:
            if action.type is not None:
                action.type(text)
            out.append(text)
        except Exception:  # noqa: BLE001 - any refusal (ArgumentTypeError, OptionError)
            pass
    return out or pool


def argv_strategy():
    """A hypothesis strategy of ``(argv, scene text)``, argv with ``{ws}`` placeholders."""
    from hypothesis import strategies as st
    subs = [sp for sp in subcommands() for _ in range(WEIGHTS.get(sp[0], 4))]

    @st.composite
    def draw(data_draw):
        path, p = data_draw(st.sampled_from(subs))
        pos, opts = options(p)
        tame = data_draw(st.booleans())  # half the lines: likely-valid values, no mutations
        pick = valid_values if tame else values_for
        argv = list(path)
        for a in pos:
            n = 1 if a.nargs in (None, 1) else 2 if a.nargs == 2 else data_draw(
                st.integers(0, 2))
            if not tame and data_draw(st.integers(0, 9)) == 0:
                continue  # a missing argument
            argv += [data_draw(st.sampled_from(pick(a))) for _ in range(n)]
        if not tame and data_draw(st.integers(0, 14)) == 0:
            argv.append(data_draw(st.sampled_from(MESHES)))  # an extra argument
        chosen = data_draw(st.lists(st.sampled_from(opts), max_size=4, unique_by=id)) \
            if opts else []
        for a in chosen:
            flag = data_draw(st.sampled_from(a.option_strings))
            if a.nargs == 0:
                argv.append(flag)
                continue
            n = 2 if a.nargs == 2 else 1 if a.nargs in (None, 1, "?") else data_draw(
                st.integers(0, 3))
            if not tame and data_draw(st.integers(0, 19)) == 0:
                n = max(0, n - 1)  # too few values
            argv.append(flag)
            values = [data_draw(st.sampled_from(pick(a))) for _ in range(n)]
            if tame and n == 2 and all(_NUMERIC.fullmatch(v) for v in values):
                values.sort(key=float)  # NEAR <= FAR
            argv += values
        if not tame and data_draw(st.integers(0, 19)) == 0:
            argv.append(data_draw(st.sampled_from(["--bogus", "-z", "--", "--json=1", "-h"])))
        if data_draw(st.booleans()):
            if any("--json" in a.option_strings for a in opts):
                argv.append("--json")
        # keep valid runs cheap: small images and one timed frame unless drawn
        flags = {s for a in opts for s in a.option_strings}
        if "--size" in flags and "--size" not in argv:
            argv += ["--size", data_draw(st.sampled_from(["8x8", "4x6", "16"]))]
        if "--repeat" in flags and "--repeat" not in argv:
            argv += ["--repeat", "1"]
        if path == ("demo",) and "--out" not in argv:
            argv += ["--out", "{ws}/out/demo"]
        if "--workers" in flags and "--workers" not in argv:
            argv += ["--workers", "0"]  # a sweep in this process, not a cluster per run
        if "--vary" in flags and not any(a.startswith("image.size") for a in argv):
            argv += ["--vary", "image.size=8x8"]
        scene = data_draw(scene_strategy())
        return argv, scene
    return draw()


def scene_strategy():
    """TOML text of a scene with random tables, keys and value types."""
    from hypothesis import strategies as st

    import slicer.pipeline.scene
    SCENE_KEYS = getattr(slicer.pipeline.scene, "SCENE_KEYS", None) or getattr(slicer.pipeline.scene, "_KNOWN")

    @st.composite
    def draw(data_draw):
        import tomli_w
        doc = {"mesh": {"source": data_draw(st.sampled_from(
            ["tiny.off", "tiny.off", "tiny.vtu", "default", "missing.off", 3, "../in/tiny.off"]))}}
        tables = [t for t in SCENE_KEYS if t != "extra"] + ["extra", "veiw", "colour"]
        for _ in range(data_draw(st.integers(0, 4))):
            table = data_draw(st.sampled_from(tables))
            known = sorted(SCENE_KEYS.get(table) or {}) + EXTRA_KEYS
            body = doc.setdefault(table, {})
            for _ in range(data_draw(st.integers(1, 3))):
                key = data_draw(st.sampled_from(known))
                body[key] = data_draw(st.sampled_from(TOML_VALUES))
        if data_draw(st.integers(0, 3)) == 0:  # a valid transfer function, one key changed
            doc["transfer"] = {"colors": [[0.0, "#000000"], [1.0, "#ffffff"]],
                               "opacity": [[0.0, 0.0], [1.0, 0.8]], "unit_distance": 0.5}
            key = data_draw(st.sampled_from(sorted(SCENE_KEYS.get("transfer") or ["colors"])
                                            + ["colour"]))
            doc["transfer"][key] = data_draw(st.sampled_from(TOML_VALUES))
        if data_draw(st.integers(0, 9)) == 0:
            doc["loose"] = data_draw(st.sampled_from(TOML_VALUES))  # a top-level key
        for t in ("image",):  # keep valid runs cheap
            if "size" not in doc.get(t, {}):
                doc.setdefault(t, {})["size"] = [8, 8]
        try:
            return tomli_w.dumps(doc)
        except (TypeError, ValueError):  # e.g. a mixed array tomli_w refuses
            return "[mesh]\nsource = \"tiny.off\"\n"
    return draw()
