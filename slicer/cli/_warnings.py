"""Warnings on the command line: each one line ``slicer: warning: ...`` on
stderr (no source path, no code line), at most once per run; ``-q/--quiet``
silences them, ``--strict`` turns the first into an error (exit 1).

The library warns with :func:`warnings.warn` as usual; :func:`cli_warnings`
decides what the user sees. Deprecation warnings are for developers (third-party
ones are fixed where they arise): hidden unless ``--debug``. See docs/robustness.md.
"""

from __future__ import annotations

import contextlib
import sys
import warnings

from ..errors import StrictError

#: Categories a user of the command line never sees (``--debug`` shows them).
HIDDEN = (DeprecationWarning, PendingDeprecationWarning, FutureWarning, ImportWarning,
          ResourceWarning)


def one_line(text) -> str:
    """``text`` on one line (newlines and runs of blanks become one space)."""
    return " ".join(str(text).split())


@contextlib.contextmanager
def cli_warnings(*, quiet=False, strict=False, debug=False):
    """Within the block, warnings print as ``slicer: warning: <message>`` (once
    each), print nothing (``quiet``) or raise :class:`~slicer.errors.StrictError`
    (``strict``). Yields the list of the messages shown (or raised)."""
    shown = []

    def show(message, category, filename, lineno, file=None, line=None):
        if not debug and "Deprecation" in category.__name__:  # PyVistaDeprecationWarning is
            return                                            # no DeprecationWarning subclass
        text = one_line(message)
        if strict:
            shown.append(text)
            raise StrictError(f"{text} (--strict: warnings are errors)")
        if text in shown:
            return
        shown.append(text)
        if quiet:
            return
        where = f" [{category.__name__} at {filename}:{lineno}]" if debug else ""
        print(f"slicer: warning: {text}{where}", file=sys.stderr, flush=True)

    with warnings.catch_warnings():
        warnings.simplefilter("always")  # "once per run" is ours: by text, not by location
        if not debug:
            for category in HIDDEN:
                warnings.simplefilter("ignore", category)
        warnings.showwarning = show
        yield shown
