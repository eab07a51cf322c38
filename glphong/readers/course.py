"""Reading a course ``.npy`` file without running anything stored in it.

A course scene is a dict saved with ``np.save``, which NumPy stores as a pickle: loading it with
``np.load(allow_pickle=True)`` would call whatever callable the file names (a hostile file can name
``os.system``). Here the pickle is read by an unpickler that can build only what a course scene is
made of (docs/conventions.md section 7): NumPy arrays, dtypes and scalars, and Python dicts, lists,
tuples, strings, numbers, booleans and None. Any other global the file names is refused with an
error naming it, before anything is called. Files whose array is not of object dtype are read
with ``allow_pickle=False``.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import numpy as np

from ..errors import SceneFileError

#: How deep dicts, lists and object arrays may nest in a course file (the course's own is 2 deep).
MAX_DEPTH = 32
#: The largest ``.npy`` header read (NumPy's own default bound).
MAX_HEADER = 10_000


class _ArrayType:
    """Stands for ``numpy.ndarray`` inside the pickle: something `_reconstruct` accepts as the array
    type, and that cannot itself be called with the file's arguments."""

    __slots__ = ()


_ARRAY = _ArrayType()


def _reconstruct(subtype, shape, typecode):
    # What ndarray.__reduce__ names: an empty array that the pickle's BUILD fills with its state
    # (shape, dtype and data, checked against each other by ndarray.__setstate__).
    if subtype is not _ARRAY:
        raise pickle.UnpicklingError(f"an array of type {type(subtype).__name__}")
    return np.ndarray.__new__(np.ndarray, (0,), np.uint8)


def _scalar(dtype, data=None):
    if not isinstance(dtype, np.dtype):
        raise pickle.UnpicklingError(f"a scalar of {type(dtype).__name__}")
    if dtype.hasobject:
        return data
    if not isinstance(data, bytes) or len(data) != dtype.itemsize:
        raise pickle.UnpicklingError(f"a {dtype} scalar of {len(data or b'')} bytes")
    return np.frombuffer(data, dtype)[0]


def _dtype(spec, align=False, copy=False):
    if not isinstance(spec, str):
        raise pickle.UnpicklingError(f"a dtype from {type(spec).__name__}")
    return np.dtype(spec, align=bool(align), copy=bool(copy))


# Module prefixes: NumPy 1 pickles name numpy.core, NumPy 2 numpy._core.
_ALLOWED = {
    ("numpy", "ndarray"): _ARRAY,
    ("numpy", "dtype"): _dtype,
}
for _core in ("numpy.core", "numpy._core"):
    _ALLOWED[(f"{_core}.multiarray", "_reconstruct")] = _reconstruct
    _ALLOWED[(f"{_core}.multiarray", "scalar")] = _scalar


class _CourseUnpickler(pickle.Unpickler):
    def find_class(self, module, name):
        try:
            return _ALLOWED[(module, name)]
        except KeyError:
            raise _Refused(f"{module}.{name}") from None


class _Refused(pickle.UnpicklingError):
    """The pickle names a global that a course scene never holds."""


def read_npy(path: Path):
    """The object stored in the ``.npy`` file `path`: an array, or (for an object array of shape
    ``()``, as ``np.save`` writes a dict) the object it holds, checked to be made only of what a
    course scene holds. Raises SceneFileError naming the file and what was refused."""
    try:
        with open(path, "rb") as fp:
            version = np.lib.format.read_magic(fp)
            read_header = (
                np.lib.format.read_array_header_1_0
                if version == (1, 0)
                else np.lib.format.read_array_header_2_0
            )
            shape, fortran, dtype = read_header(fp, max_header_size=MAX_HEADER)
            if not dtype.hasobject:
                fp.seek(0)
                return np.load(fp, allow_pickle=False)
            payload = fp.read()
    except OSError as exc:
        raise SceneFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except (ValueError, EOFError) as exc:
        raise SceneFileError(f"{path}: not a readable .npy file ({exc})") from None
    try:
        loaded = _CourseUnpickler(io.BytesIO(payload), encoding="latin1").load()
    except _Refused as exc:
        raise SceneFileError(
            f"{path}: refused to read: the file names {exc}, which a course scene does not hold "
            f"(it may hold only arrays, numbers, strings, lists and dicts)"
        ) from None
    except RecursionError:
        raise SceneFileError(f"{path}: not a course scene: nested more than Python can read") from None
    except Exception as exc:  # a corrupt pickle raises many kinds
        raise SceneFileError(f"{path}: not a readable .npy file ({type(exc).__name__}: {exc})") from None
    if not isinstance(loaded, np.ndarray) or loaded.shape != tuple(shape):
        raise SceneFileError(
            f"{path}: not a readable .npy file (its header says an array of shape {tuple(shape)}, "
            f"its data holds {type(loaded).__name__})"
        )
    problem = _check(loaded, "the file", 0)
    if problem:
        raise SceneFileError(f"{path}: refused to read: {problem}")
    return loaded.item() if loaded.shape == () else loaded


def _check(value, where: str, depth: int) -> str | None:
    """Why `value` is not made of what a course scene holds, or None."""
    if depth > MAX_DEPTH:
        return f"{where} nests more than {MAX_DEPTH} deep"
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes, np.generic)):
        return None
    if isinstance(value, np.ndarray):
        if type(value) is not np.ndarray:
            return f"{where} is an array of type {type(value).__name__}"
        if value.dtype.hasobject:
            if value.dtype != object:
                return f"{where} is a structured array holding objects"
            for i, item in enumerate(value.flat):
                problem = _check(item, f"{where}[{i}]", depth + 1)
                if problem:
                    return problem
        return None
    if isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            problem = _check(item, f"{where}[{i}]", depth + 1)
            if problem:
                return problem
        return None
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                return f"{where} has a key of type {type(key).__name__} ({key!r:.40})"
            problem = _check(item, f"{where}[{key!r}]", depth + 1)
            if problem:
                return problem
        return None
    return f"{where} holds a {type(value).__name__}"
