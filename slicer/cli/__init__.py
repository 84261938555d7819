"""The ``slicer`` command line.

Each subcommand lives in its own module of this package and defines
``register(subparsers)``, which adds its parser and sets ``func`` (a callable
taking the parsed arguments and returning a dict, printed with ``--json``, or
None). Modules are discovered automatically, so adding a command touches no
shared file.

Exit codes: 0 success, 1 a user error (bad file, bad option value: one line
``slicer: error: ...`` on stderr, no traceback; ``--debug`` shows it), 2 bad
usage (argparse: one line too), 130 interrupted (Ctrl-C: one line, no partial
or temporary file left). Warnings are one line each (``slicer: warning: ...``,
:mod:`._warnings`); ``-q`` silences them, ``--strict`` makes them errors.
Option values are checked as they are parsed (:mod:`._common`,
:mod:`slicer.validate`). See docs/robustness.md.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import sys

from ..errors import SlicerError
from ..files import json_default
from ._warnings import cli_warnings, one_line


class Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (``slicer: error: ...``, exit 2)."""

    def error(self, message):
        self.exit(2, f"slicer: error: {one_line(message)} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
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
    """Run one command line; returns the exit code (0, 1, 2 or 130)."""
    from ..progress import quiet, set_quiet
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    was_quiet = quiet()
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # --help, --version, usage errors
            return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        debug = getattr(args, "debug", False)
        set_quiet(was_quiet or getattr(args, "quiet", False))  # --quiet: no progress bars
        with cli_warnings(quiet=getattr(args, "quiet", False),
                          strict=getattr(args, "strict", False), debug=debug):
            result = args.func(args)
            if isinstance(result, int):
                return result
            if result is not None and getattr(args, "json", False):
                json.dump(result, sys.stdout, default=json_default)
                sys.stdout.write("\n")
                sys.stdout.flush()
        return 0
    except KeyboardInterrupt:
        print("slicer: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `slicer ... --json | head`: the reader is gone
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (SlicerError, OSError, ValueError, MemoryError) as exc:
        if debug:
            raise
        print(f"slicer: error: {_message(exc)}", file=sys.stderr)
        return 1
    finally:
        set_quiet(was_quiet)


def _message(exc) -> str:
    """One line for an error: its text (the type's name when it has none)."""
    if isinstance(exc, MemoryError):
        return f"out of memory{': ' + one_line(exc) if str(exc) else ''}"
    if isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror}"  # not "[Errno 13] Permission denied: 'x'"
    return one_line(exc) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
