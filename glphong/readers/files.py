"""The files a mesh file names (an OBJ's MTL libraries and textures, a glTF's buffers and
images), read by one rule: only a regular file inside the mesh file's folder (or a folder
below it) is read. Anything else (an absolute path or ``../`` leading out of the folder, a
link to a place outside it, a FIFO, a device such as ``/dev/stdin``, a folder) is not opened
at all, so it can neither block a read nor reach a file the mesh file's author should not see;
the readers warn and draw the part without it.

`load_trimesh` reads a mesh file with trimesh under that rule (trimesh reads MTL files,
textures and glTF buffers through the resolver it is given).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: Why `named_file` refused a name, by its reason code.
REASONS = {
    "outside": (
        "is outside the folder of the file that names it (only files in that folder or below are read)"
    ),
    "missing": "not found",
    "special": "is not a regular file (a FIFO, device or folder is never opened)",
}


def is_regular(path: str | os.PathLike) -> bool:
    """Whether `path` is a regular file (links followed), found without opening it: a FIFO,
    a device or a folder is not."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


def named_file(folder: Path, name: str) -> tuple[Path, str | None]:
    """(path, None) for the file `name` (relative to `folder`, as a mesh file names it) where it
    may be read, else (path, reason code of `REASONS`)."""
    text = name.strip().replace("\\", "/")
    root = Path(os.path.realpath(folder))
    given = Path(os.path.expanduser(text)) if text.startswith("~") else Path(text)
    path = Path(os.path.realpath(root / given))
    if path != root and root not in path.parents:
        return path, "outside"
    if not path.exists():
        return path, "missing"
    if not is_regular(path):
        return path, "special"
    return path, None


def _resolver_class():
    from trimesh.resolvers import FilePathResolver

    class GuardedResolver(FilePathResolver):
        """trimesh's file resolver under the rule of `glphong.readers.files`: a name is read
        only where `named_file` allows it (no fallback to another name in the folder)."""

        def get(self, name: str):
            path, reason = named_file(Path(self.parent), str(name))
            if reason is not None:
                raise FileNotFoundError(f"{name}: {REASONS[reason]}")
            with open(path, "rb") as fh:
                return fh.read()

        def namespaced(self, namespace: str):
            return GuardedResolver(os.path.join(self.parent, namespace))

    return GuardedResolver


def load_trimesh(path: str | os.PathLike, **kwargs):
    """``trimesh.load(path, process=False, **kwargs)`` with the files `path` names read under
    the rule above. trimesh's log records (some with a traceback, such as its fallback where
    SciPy is missing) reach only the handlers a program has set up: where there are none,
    they are not printed (glphong's own errors and warnings say what is wrong with a file)."""
    import trimesh

    _quiet_trimesh_log()
    return trimesh.load(str(path), process=False, resolver=_resolver_class()(str(path)), **kwargs)


def _quiet_trimesh_log() -> None:
    """A do-nothing handler on the "trimesh" logger, so that Python's last-resort handler
    does not print its records to stderr; records still go to the root logger's handlers."""
    import logging

    log = logging.getLogger("trimesh")
    if not any(isinstance(h, logging.NullHandler) for h in log.handlers):
        log.addHandler(logging.NullHandler())


def warn(message: str) -> None:
    """A `glphong.errors.SceneFileWarning` of `message` (one line: newlines become spaces)."""
    import warnings

    from ..errors import SceneFileWarning

    warnings.warn(" ".join(message.split("\n")), SceneFileWarning, stacklevel=3)
