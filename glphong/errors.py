"""One exception family for everything glphong raises on purpose.

Each subclass also derives from the built-in exception a caller would naturally catch
(`ValueError`, `TypeError`, `FileNotFoundError`, `RuntimeError`, `MemoryError`), so
``except ValueError`` keeps working. Messages name the argument or file, what was expected and
what was given.
"""

from __future__ import annotations


class GlphongError(Exception):
    """Base class of every error glphong raises deliberately."""


class InvalidValueError(GlphongError, ValueError):
    """An argument has the right type but a wrong shape, range or value."""


class InvalidTypeError(GlphongError, TypeError):
    """An argument has the wrong type."""


class SceneFileError(GlphongError, ValueError):
    """A mesh, course ``.npy`` or scene ``.toml`` file is unreadable, corrupt or incomplete."""


class SceneFileNotFoundError(GlphongError, FileNotFoundError):
    """A file named by the caller (or by a scene file) does not exist."""


class ShaderError(GlphongError):
    """A GLSL program failed to compile or link; the message names the file and line."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None, log: str = ""):
        super().__init__(message)
        self.file = file
        self.line = line
        self.log = log


class BackendUnavailable(GlphongError, RuntimeError):
    """An OpenGL backend (EGL, OSMesa) cannot start on this machine."""


class OutOfMemoryError(GlphongError, MemoryError):
    """Not enough memory for a frame or an image of the size asked for; the message names
    the size and what its pixels alone take."""


def out_of_memory(action: str, width: int, height: int, dtype_name: str, itemsize: int) -> OutOfMemoryError:
    """The error for a `width` x `height` RGB image of `itemsize`-byte values that memory
    could not hold while doing `action` ("render", "encode the image as PNG", ...)."""
    gb = width * height * 3 * itemsize / 1e9
    return OutOfMemoryError(
        f"not enough memory to {action} at {width}x{height} ({gb:.2f} GB for the "
        f"{dtype_name} RGB pixels alone); ask for a smaller size or free memory"
    )


def describe(value) -> str:
    """A short description of a given value for error messages: type and shape or repr."""
    shape = getattr(value, "shape", None)
    if shape is not None:
        return f"{type(value).__name__} of shape {tuple(shape)} and dtype {getattr(value, 'dtype', '?')}"
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


class GlphongWarning(UserWarning):
    """Base class of the warnings glphong gives (``warnings.simplefilter("error",
    glphong.GlphongWarning)`` turns them into errors)."""


class EmptyImageWarning(GlphongWarning):
    """No surface covers a pixel of a frame: the object is outside the view, too small to
    cover a pixel centre, or has no faces with area."""


class SceneFileWarning(GlphongWarning, RuntimeWarning):
    """Part of a mesh or scene file is not used: a texture that is missing, outside the file's
    folder, too large or unreadable; a glTF extension glphong does not read; a texture on a
    mesh without texture coordinates. The message is one line naming the file and the part;
    the rest of the file is drawn."""
