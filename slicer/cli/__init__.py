"""The ``slicer`` command line.

Each subcommand lives in its own module of this package and defines
``register(subparsers)``, which adds its parser and sets ``func`` (a callable
taking the parsed arguments and returning a dict, printed with ``--json``, or
None). Modules are discovered automatically, so adding a command touches no
shared file.

Exit codes: 0 success, 1 a user error (bad file, bad option value: one line on
stderr, no traceback; ``--debug`` shows it), 2 bad usage (argparse).
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import sys

from ..errors import SlicerError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="slicer",
        description="Volume rendering of unstructured tetrahedral meshes by incremental "
                    "slicing (z-regions, Nyquist slicing, progressive LoD).")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(mod, "register"):
            mod.register(sub)
    return parser


def _version():
    from .. import __version__
    return f"slicer {__version__}"


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    if getattr(args, "quiet", False):
        from ..progress import set_quiet
        set_quiet()
    try:
        result = args.func(args)
    except KeyboardInterrupt:
        print("slicer: interrupted", file=sys.stderr)
        return 130
    except (SlicerError, OSError, ValueError) as exc:
        if debug:
            raise
        name = type(exc).__name__
        msg = str(exc).strip().replace("\n", " ") or name
        print(f"slicer: error: {msg}", file=sys.stderr)
        return 1
    if isinstance(result, int):
        return result
    if result is not None and getattr(args, "json", False):
        try:
            json.dump(result, sys.stdout, default=_json_default)
            sys.stdout.write("\n")
            sys.stdout.flush()
        except BrokenPipeError:  # e.g. `slicer ... --json | head`
            import os
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
    return 0


def _json_default(o):
    import numpy as np
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
