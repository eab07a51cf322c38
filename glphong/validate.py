"""Boundary checks shared by the scene model and the file readers.

Each check names the argument, says what was expected and what was given, and returns the
value converted to the form the rest of the package trusts (float64 arrays, Python floats).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from contextlib import contextmanager

import numpy as np

from .errors import InvalidTypeError, InvalidValueError, describe


def as_array(name: str, value, shape: tuple, *, dtype=np.float64) -> np.ndarray:
    """`value` as a finite array of `shape`; -1 in `shape` (shown as N), or a name such as
    "H", matches any length."""
    if isinstance(value, (str, bytes)) or value is None:
        raise InvalidTypeError(
            f"{name}: expected an array of shape {_shape_text(shape)}, got {describe(value)}"
        )
    arr = to_numpy(name, value, f"an array of shape {_shape_text(shape)}")
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise InvalidTypeError(f"{name}: expected numbers of shape {_shape_text(shape)}, got {describe(arr)}")
    if arr.ndim != len(shape) or any(
        s != -1 and not isinstance(s, str) and s != a for s, a in zip(shape, arr.shape)
    ):
        raise InvalidValueError(f"{name}: expected shape {_shape_text(shape)}, got shape {tuple(arr.shape)}")
    arr = arr.astype(dtype)
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InvalidValueError(f"{name}: expected finite numbers, got {bad} NaN or infinite value(s)")
    return arr


def to_numpy(name: str, value, expected: str) -> np.ndarray:
    """np.asarray(value), with ragged nested lists reported as `name`'s error."""
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidValueError(
            f"{name}: expected {expected}, got something NumPy cannot read as one ({exc})"
        ) from None


def numeric(name: str, value, expected: str) -> np.ndarray:
    """`value` as a NumPy array of numbers (not bools), any shape, not converted: None, text,
    ragged nested lists and arrays of anything else raise errors naming `name` and saying
    what was `expected`."""
    if isinstance(value, (str, bytes)) or value is None:
        raise InvalidTypeError(f"{name}: expected {expected}, got {describe(value)}")
    arr = to_numpy(name, value, expected)
    if not np.issubdtype(arr.dtype, np.number):
        raise InvalidTypeError(f"{name}: expected {expected}, got {describe(arr)}")
    return arr


def grey(value, *, nonnegative: bool = False, unit_range: bool = False) -> bool:
    """Whether `vec3` with these options reads `value` as one number for all three channels:
    only a colour or an intensity (`nonnegative` or `unit_range`) given as a real number,
    which means grey."""
    return (nonnegative or unit_range) and isinstance(value, numbers.Real) and not isinstance(value, bool)


def vec3(name: str, value, *, nonnegative: bool = False, unit_range: bool = False) -> np.ndarray:
    """A finite 3-vector; a scalar is broadcast only where that is natural (colours, see `grey`)."""
    if grey(value, nonnegative=nonnegative, unit_range=unit_range):
        value = (value, value, value)
    arr = _plain_vec3(value)
    if arr is None:
        arr = as_array(name, value, (3,))
    if nonnegative and np.any(arr < 0):
        raise InvalidValueError(f"{name}: expected values >= 0, got {arr.tolist()}")
    if unit_range and np.any((arr < 0) | (arr > 1)):
        raise InvalidValueError(f"{name}: expected values in [0, 1], got {arr.tolist()}")
    return arr


def _plain_vec3(value) -> np.ndarray | None:
    """A copy of `value` when it is plainly three finite float64s (a float64 array of shape
    (3,), or a tuple or list of three Python floats or ints), else None: the common case,
    checked without NumPy's general machinery (a camera per frame of an orbit has three)."""
    kind = type(value)
    if kind is np.ndarray:
        if value.shape != (3,) or value.dtype != np.float64:
            return None
        items = value.tolist()
    elif (kind is tuple or kind is list) and len(value) == 3:
        items = value
        if not all(type(x) is float or type(x) is int for x in items):
            return None
    else:
        return None
    if not all(math.isfinite(x) for x in items):
        return None  # as_array says which
    return np.array(items, dtype=np.float64)


def real(
    name: str,
    value,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """A finite real number within the given bounds (closed unless `*_open`)."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (numbers.Real, np.number))
        or (isinstance(value, np.ndarray))
    ):
        if isinstance(value, np.ndarray) and value.shape == () and np.issubdtype(value.dtype, np.number):
            value = value.item()
        else:
            raise InvalidTypeError(f"{name}: expected a real number, got {describe(value)}")
    x = float(value)
    if not np.isfinite(x):
        raise InvalidValueError(f"{name}: expected a finite number, got {x}")
    if low is not None and (x < low or (low_open and x == low)):
        raise InvalidValueError(f"{name}: expected a value {'>' if low_open else '>='} {low:g}, got {x:g}")
    if high is not None and (x > high or (high_open and x == high)):
        raise InvalidValueError(f"{name}: expected a value {'<' if high_open else '<='} {high:g}, got {x:g}")
    return x


def integer(name: str, value, *, low: int | None = None, high: int | None = None) -> int:
    """A whole number (a Python or NumPy int) within the given closed bounds."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InvalidTypeError(f"{name}: expected an integer, got {describe(value)}")
    x = int(value)
    if low is not None and x < low:
        raise InvalidValueError(f"{name}: expected an integer >= {low}, got {x}")
    if high is not None and x > high:
        raise InvalidValueError(f"{name}: expected an integer <= {high}, got {x}")
    return x


def choice(name: str, value, options) -> str:
    """One of a fixed set of names."""
    if not isinstance(value, str) or value not in options:
        raise InvalidValueError(f"{name}: expected one of {', '.join(map(repr, options))}, got {value!r}")
    return value


def names(name: str, value, allowed, expected: str) -> tuple[str, ...]:
    """`value`, names from `allowed` as a sequence or one comma-separated string ("a,b"), each
    at most once, as a tuple (None: none); else a one-line error naming `name`, saying
    `expected` and showing what was given."""
    if value is None:
        return ()
    given = [v.strip() for v in value.split(",")] if isinstance(value, str) else list(value)
    if any(n not in allowed for n in given) or len(set(given)) != len(given):
        shown = value if isinstance(value, str) else ",".join(map(str, value))
        raise InvalidValueError(f"{name}: expected {expected}, got {shown!r}")
    return tuple(given)


@contextmanager
def renamed(names: Mapping[str, str]):
    """Re-raise a check's error raised inside under the caller's names: the message's leading
    argument name, or names ("eye, target: ..."), is looked up in `names` (others are kept).
    A reader of another layout uses it so that errors name its keys, not the scene model's
    arguments."""
    try:
        yield
    except (InvalidValueError, InvalidTypeError) as exc:
        head, sep, rest = str(exc).partition(": ")
        new = ", ".join(names.get(n, n) for n in head.split(", "))
        if not sep or new == head:
            raise
        raise type(exc)(f"{new}: {rest}") from None


def _shape_text(shape: tuple) -> str:
    return "(" + ", ".join("N" if s == -1 else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
