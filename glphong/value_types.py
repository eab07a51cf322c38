"""Value semantics shared by the scene model's types: read-only arrays, and equality and hashing
by value (arrays compared element by element), so that equal scenes compare equal."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import Any, ClassVar, Union

import numpy as np

#: A 3-vector field: given as any sequence of 3 numbers (or an array), stored as a read-only
#: float64 array of shape (3,).
Vec3 = Union[Sequence[float], np.ndarray]


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr)
    arr.flags.writeable = False
    return arr


class _ValueEquality:
    """== and hash by value for the frozen dataclasses below, whose fields hold NumPy arrays
    (the generated ones would ask an array for its truth value). A Mesh compares by identity."""

    __dataclass_fields__: ClassVar[dict[str, Any]]  # set by @dataclass on each subclass

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    def __hash__(self):
        return hash(tuple(_key(getattr(self, f.name)) for f in fields(self)))


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b)
    return a == b


def _key(value):
    return tuple(value.ravel().tolist()) if isinstance(value, np.ndarray) else value
