"""Checks of values where they enter (command-line options, scene keys,
parameters): the right type, finite, in range, one of the choices, with the
name of what is checked in the message (``--azimuth must be a finite number,
got nan``; ``[view] azimuth must be a number, got 'thirty'``).

Every check takes ``name`` (how the message names the value) and ``error``
(the :mod:`slicer.errors` type to raise; :class:`~slicer.errors.OptionError`
by default) and returns the value converted. ``docs/robustness.md`` lists
what is checked where.
"""

from __future__ import annotations

import difflib
import math
import numbers

from .errors import OptionError

__all__ = ["number", "positive", "finite", "choice", "text", "flag", "vector", "suggest",
           "describe_range"]


def _shown(value) -> str:
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return repr(int(value))
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return repr(float(value))  # numpy scalars as plain numbers
    return repr(value)


def describe_range(lo=None, hi=None, lo_open=False, hi_open=False) -> str:
    """``"positive"``, ``"at least 1"``, ``"in [0, 1)"``, ... (for messages)."""
    def g(x):
        return f"{x:g}" if isinstance(x, float) else str(x)
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{g(lo)}, {g(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        if lo == 0 and lo_open:
            return "positive"
        return f"{'greater than' if lo_open else 'at least'} {g(lo)}"
    if hi is not None:
        return f"{'less than' if hi_open else 'at most'} {g(hi)}"
    return ""


def number(value, name, *, lo=None, hi=None, lo_open=False, hi_open=False, integer=False,
           error=OptionError, shown=None, also=None):
    """``value`` as a finite float (an int when ``integer``) within the limits.

    Parameters
    ----------
    value : object
        A number (``bool`` is not one; an integral float passes as an integer).
    name : str
        Names the value in messages: ``"--regions"``, ``"[view] azimuth"``.
    lo, hi : float, optional
        Limits, inclusive unless ``lo_open`` / ``hi_open``.
    integer : bool
        Require an integer (returned as ``int``).
    error : type
        The exception raised.
    shown : str, optional
        How the message shows the value (default: its repr; the CLI passes the text typed).
    also : str, optional
        Another accepted value, for the message (``"'auto'"``).

    Raises
    ------
    error
        ``"<name> must be <what>, got <value>"``.
    """
    got = shown if shown is not None else _shown(value)
    if len(got) > 60:
        got = got[:40] + f"... ({len(got)} characters)"
    desc = describe_range(lo, hi, lo_open, hi_open)
    if lo is None and hi is None:
        what = "an integer" if integer else "a finite number"
    elif integer:
        what = "a positive integer" if desc == "positive" else f"an integer {desc}"
    else:
        what = desc if desc == "positive" else f"a number {desc}"
    if also:
        what = f"{what} or {also}"

    def fail():
        raise error(f"{name} must be {what}, got {got}")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        fail()
    try:
        v = float(value)
    except OverflowError:  # an integer beyond float64
        raise error(f"{name} must be {what}, got {got} (too large)") from None
    if not math.isfinite(v) or (integer and not v.is_integer()):
        fail()
    if integer:
        v = int(value) if isinstance(value, numbers.Integral) else int(v)
    if ((lo is not None and (v < lo or (lo_open and v == lo)))
            or (hi is not None and (v > hi or (hi_open and v == hi)))):
        fail()
    return v


def positive(value, name, *, integer=False, error=OptionError, shown=None):
    """A finite number > 0 (:func:`number` with ``lo=0, lo_open=True``)."""
    return number(value, name, lo=0, lo_open=True, integer=integer, error=error, shown=shown)


def finite(value, name, *, error=OptionError, shown=None) -> float:
    """Any finite number (angles, depths)."""
    return number(value, name, error=error, shown=shown)


def as_float(value, name, *, error=OptionError) -> float:
    """``float(value)``, unchecked beyond that (NaN and infinities pass; ``bool`` is
    no number): the first step of a caller's own checks.

    >>> as_float("2.5", "t")
    2.5
    >>> as_float(True, "t", error=ValueError)
    Traceback (most recent call last):
    ...
    ValueError: t must be a number, got True
    """
    if isinstance(value, bool):
        raise error(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise error(f"{name} must be a number, got {value!r}") from None


def suggest(word, known) -> str:
    """``" did you mean 'azimuth'?"`` for the closest of ``known`` (difflib), or ``""``."""
    close = difflib.get_close_matches(str(word), [str(k) for k in known], n=1, cutoff=0.6)
    return f" did you mean {close[0]!r}?" if close else ""


def choice(value, name, choices, *, error=OptionError):
    """``value`` if it is one of ``choices`` (strings), else an error listing them."""
    if isinstance(value, str) and value in choices:
        return value
    hint = suggest(value, choices) if isinstance(value, str) else ""
    raise error(f"{name} must be one of {', '.join(choices)}, got {_shown(value)}"
                + (f";{hint}" if hint else ""))


def text(value, name, *, error=OptionError) -> str:
    """A string."""
    if not isinstance(value, str):
        raise error(f"{name} must be a string, got {_shown(value)}")
    return value


def flag(value, name, *, error=OptionError) -> bool:
    """``true`` or ``false``."""
    if not isinstance(value, bool):
        raise error(f"{name} must be true or false, got {_shown(value)}")
    return value


def vector(value, name, n=None, *, lo=None, hi=None, error=OptionError, min_len=1,
           also=None) -> tuple:
    """A list of ``n`` finite numbers (any length >= ``min_len`` when ``n`` is None),
    each within ``[lo, hi]``."""
    count = f"{n} " if n is not None else (f"{min_len} or more " if min_len > 1 else "")
    limits = "" if lo is None and hi is None else " " + describe_range(lo, hi)
    want = f"a list of {count}finite numbers{limits}" + (f" or {also}" if also else "")
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        raise error(f"{name} must be {want}, got {_shown(value)}")
    if (n is not None and len(value) != n) or len(value) < min_len:
        raise error(f"{name} must be {want}, got {_shown(value)}")
    out = []
    for x in value:
        if (isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(x)
                or (lo is not None and x < lo) or (hi is not None and x > hi)):
            raise error(f"{name} must be {want}, got {_shown(value)}")
        out.append(float(x))
    return tuple(out)
