"""Writing output files: atomically (a temporary name beside the target, then a
rename), and checked before the work that produces them."""

from __future__ import annotations

import contextlib
import os
import stat


def temporary_name(path, suffix="") -> str:
    """The temporary file :func:`atomic_write` writes before renaming it to ``path``."""
    path = os.fspath(path)
    return f"{path}.tmp{os.getpid()}{suffix}"


@contextlib.contextmanager
def atomic_write(path, suffix=""):
    """Yield a temporary path beside ``path``; on success it is renamed to
    ``path``, on any error (or interrupt) it is removed. Parent folders are made.

    ``suffix`` ends the temporary name (writers such as Pillow and NumPy choose
    the format from it).
    """
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = temporary_name(path, suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def input_problem(path, what="a file"):
    """Why ``path`` cannot be read as ``what`` (``"a mesh file"``), or None: missing, a
    directory, not a regular file (a device, a FIFO), or unreadable (permissions).

    Opens nothing that could block (a FIFO is named, not opened)."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        return "no such file"
    except NotADirectoryError:
        return "no such file (a parent is not a directory)"
    except OSError as exc:
        return f"cannot read: {exc.strerror or exc}"
    if stat.S_ISDIR(st.st_mode):
        return f"is a directory, not {what}"
    if not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a file")
        return f"not {what}: {kind}, not a regular file"
    try:
        with open(p, "rb"):
            pass
    except OSError as exc:
        return f"cannot read: {exc.strerror or exc}"
    return None


def check_output_path(path, option="--out", suffix=".png"):
    """Fail early when ``path`` cannot be written: it is a directory, a file
    stands where a parent directory must be, or the nearest existing parent is
    not writable, or the temporary name beside it would be too long.

    Raises
    ------
    OSError
        ``IsADirectoryError``, ``NotADirectoryError`` or ``PermissionError``,
        with the option and path in the message.
    """
    p = os.path.abspath(os.fspath(path))
    if os.path.isdir(p):
        raise IsADirectoryError(f"{option} {path}: is a directory")
    parent = os.path.dirname(p)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise NotADirectoryError(f"{option} {path}: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"{option} {path}: cannot write in {parent}")
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):  # pragma: no cover - not POSIX
        return
    tmp = os.path.basename(temporary_name(p, suffix))
    if len(tmp.encode()) > name_max:
        raise OSError(f"{option} {path}: file name too long ({name_max} bytes at most, "
                      "with the temporary suffix)")


def json_default(o):
    """``json.dump``'s ``default``: NumPy scalars and arrays as Python numbers and lists."""
    import numpy as np
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
