"""Parameter checks: one helper per kind, one message format, one error type.

Every library entry point that takes a number checks it with these, so a bad value reads
the same wherever it is given: ``Owner.name must be ..., got ...``, where ``Owner`` is the
class or the function that takes it (``FieldParams.rho0``, ``sweep.step_sizes``). The
error is :class:`ParameterError` (a ``ValueError``), and only bad input raises it: the CLI
turns it into exit status 2, while any other ``ValueError`` is a bug (exit status 1).

This module sits in the lowest layer and loads nothing but NumPy, so every layer (timing
too, which loads no JAX) shares it.

>>> from potnav.worlds.checks import positive
>>> positive("RobotParams", "mass", 2)
2.0
>>> positive("RobotParams", "mass", -1.0)
Traceback (most recent call last):
...
potnav.worlds.checks.ParameterError: RobotParams.mass must be positive and finite, got -1.0
"""

from __future__ import annotations

import numbers
import reprlib
from typing import Any

import numpy as np

__all__ = [
    "ParameterError",
    "fail",
    "show",
    "positive",
    "finite",
    "interval",
    "integer",
    "one_of",
    "boolean",
]


class ParameterError(ValueError):
    """A parameter outside its domain: bad input, reported in one line."""


_short = reprlib.Repr()
_short.maxlevel, _short.maxlist, _short.maxtuple, _short.maxdict = 3, 6, 6, 4
_short.maxstring, _short.maxother, _short.maxlong = 60, 60, 40


def show(value: Any) -> str:
    """A short repr for a message: bounded in length and depth, whatever the input."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return _short.repr(value)


def fail(owner: str, name: str, must: str, value: Any = None, *, got: str | None = None):
    """Raises ``ParameterError('{owner}.{name} must be {must}, got {value!r}')`` (or ``got``
    as it is, e.g. ``"shape (3,)"``)."""
    raise ParameterError(
        f"{owner}.{name} must be {must}, got {show(value) if got is None else got}"
    )


def _floats(owner, name, value, must, array):
    if isinstance(value, (bool, np.bool_)) or (not array and not isinstance(value, numbers.Real)):
        fail(owner, name, must, value)
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        fail(owner, name, must, value)
    if a.dtype == bool or (not array and a.ndim):
        fail(owner, name, must, value)
    return a


def positive(
    owner: str,
    name: str,
    value,
    *,
    zero: bool = False,
    lo: float | None = None,
    hi: float | None = None,
    array: bool = False,
):
    """``value`` as a float that is finite and > 0 (>= 0 with ``zero``), and within ``[lo,
    hi]`` when given; with ``array``, every entry of an array of any shape (returned as a
    float array)."""
    must = (
        ("non-negative" if zero else "positive")
        + " and finite"
        + (
            f", from {lo:g} to {hi:g}"
            if lo is not None and hi is not None
            else f", at least {lo:g}"
            if lo is not None
            else f", at most {hi:g}"
            if hi is not None
            else ""
        )
    )
    a = _floats(owner, name, value, must, array)
    ok = np.isfinite(a) & ((a >= 0) if zero else (a > 0))
    if lo is not None:
        ok &= a >= lo
    if hi is not None:
        ok &= a <= hi
    if not np.all(ok) or a.size == 0:
        fail(owner, name, must, value)
    return a if array else float(a)


def finite(owner: str, name: str, value, *, array: bool = False):
    """``value`` as a finite float (with ``array``, a float array of finite entries)."""
    must = "finite"
    a = _floats(owner, name, value, must, array)
    bad = ~np.isfinite(a)
    if np.any(bad):
        if a.ndim:
            first = tuple(int(i) for i in np.argwhere(bad)[0])
            fail(
                owner,
                name,
                must,
                got=f"{int(bad.sum())} non-finite value(s), the first at "
                f"index {first[0] if len(first) == 1 else first}",
            )
        fail(owner, name, must, value)
    return a if array else float(a)


def interval(
    owner: str, name: str, value, lo: float, hi: float, *, closed: str = "[]", array: bool = False
):
    """``value`` as a float in the interval from ``lo`` to ``hi``, closed at the ends that
    ``closed`` names by bracket (``"[]"``, ``"[)"``, ``"(]"``, ``"()"``); with ``array``,
    every entry of an array."""
    must = f"in {closed[0]}{lo:g}, {hi:g}{closed[1]}"
    a = _floats(owner, name, value, must, array)
    ok = (
        np.isfinite(a)
        & ((a >= lo) if closed[0] == "[" else (a > lo))
        & ((a <= hi) if closed[1] == "]" else (a < hi))
    )
    if not np.all(ok) or a.size == 0:
        fail(owner, name, must, value)
    return a if array else float(a)


def integer(owner: str, name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an int (a Python or NumPy integer, not a bool or a float) in ``[lo, hi]``."""
    must = (
        "an integer"
        + (f" >= {lo}" if lo is not None and hi is None else "")
        + (f" from {lo} to {hi}" if lo is not None and hi is not None else "")
        + (f" <= {hi}" if hi is not None and lo is None else "")
    )
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        fail(owner, name, must, value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        fail(owner, name, must, value)
    return int(value)


def one_of(owner: str, name: str, value, choices):
    """``value`` if it is one of ``choices`` (a sequence or a mapping's keys)."""
    names = tuple(choices)
    if not isinstance(value, str) or value not in names:
        fail(owner, name, f"one of {names}", value)
    return value


def boolean(owner: str, name: str, value) -> bool:
    """``value`` if it is a bool (Python or NumPy)."""
    if not isinstance(value, (bool, np.bool_)):
        fail(owner, name, "True or False", value)
    return bool(value)
