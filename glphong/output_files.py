"""Output files written whole or not at all: a temporary beside the target renamed over it (a
device, a FIFO or a link's target is written into), outputs checked before anything is drawn,
the temporaries a killed writer left removed, and folders staged and moved into place."""

from __future__ import annotations

import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import BinaryIO, Callable, Union

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

from .errors import (
    GlphongError,
    InvalidTypeError,
    InvalidValueError,
    SceneFileNotFoundError,
)

PathLike = Union[str, os.PathLike]


def output_path(path: PathLike, name: str = "path") -> Path:
    """`path` checked as the name of a file to write: not empty, not a folder (".", "dir/").
    Errors name `name` (the argument or flag the user gave it with)."""
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidTypeError(f"{name}: expected a file path, got {type(path).__name__}")
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if text == "":
        raise InvalidValueError(f"{name}: expected a file name, got an empty string")
    p = Path(text)
    if text.endswith(("/", os.sep)) or p.name in ("", ".", "..") or p.is_dir():
        raise InvalidValueError(f"{name}: expected a file name, got the folder {text!r}")
    return p


def write_file(
    path: PathLike, data: bytes | Callable[[BinaryIO], None], *, what: str = "file", name: str = "path"
) -> Path:
    """Write `data` (bytes, or ``data(file)`` that writes them) to `path` so that a failure
    leaves nothing half-written, and never replaces what is not a regular file:

    - a regular file, or a new one: written beside it under a temporary name, then renamed
      into place (the old file stays whole until then; a failure removes the temporary);
    - a symbolic link: the same for the file it points to (the link stays a link);
    - anything else that exists (``/dev/null``, a FIFO, a terminal): written straight into it.

    A full device (ENOSPC) and every other OS error become a `GlphongError` naming `path`
    as given (never the temporary). The temporary (``.NAME.XXXXXXXX.tmp``) is locked (flock)
    while it is written, so that `remove_stale_temporaries_of` removes only those of writers
    that were killed. Returns `path`."""
    path = output_path(path, name)
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    if target.is_dir():
        raise InvalidValueError(
            f"{name}: expected a file name, got {str(path)!r}, a link to the folder {str(target)!r}"
        )

    def fail(exc: OSError) -> GlphongError:
        return GlphongError(f"{path}: cannot write the {what}: {exc.strerror or exc}")

    try:
        mode = target.stat().st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise fail(exc) from None
    if mode is not None and not stat.S_ISREG(mode):
        try:
            with open(target, "wb") as fh:
                _write(fh, data)
        except OSError as exc:
            raise fail(exc) from None
        return path
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise SceneFileNotFoundError(
            f"{path}: cannot write the {what}, folder {str(folder)!r} does not exist"
        )
    try:
        fd, tmp = _locked_temporary(folder, target.name)
    except OSError as exc:
        raise fail(exc) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            _write(fh, data)
        os.chmod(tmp, _new_file_mode(target))  # mkstemp makes 0600; an image is an ordinary file
        os.replace(tmp, target)
    except BaseException as exc:
        with suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise fail(exc) from None
        raise
    return path


def check_writable(path: PathLike, name: str = "path") -> None:
    """Raise (naming `name`, the argument or flag) where `write_file` could not write `path`
    for lack of its folder or of permission, so that a command checks all its outputs before
    it writes the first."""
    p = output_path(path, name)
    target = Path(os.path.realpath(p))
    if target.exists() and not target.is_file():  # /dev/null, a FIFO: written straight into
        if not os.access(target, os.W_OK):
            raise GlphongError(f"{name}: cannot write {str(p)!r}: permission denied")
        return
    folder = target.parent
    if not folder.is_dir():
        raise SceneFileNotFoundError(
            f"{name}: cannot write {str(p)!r}: the folder {str(p.parent)!r} does not exist"
        )
    if not os.access(folder, os.W_OK | os.X_OK):
        raise GlphongError(f"{name}: cannot write {str(p)!r}: the folder {str(p.parent)!r} is not writable")


#: The temporary names `write_file` writes under: ".NAME." + tempfile's 8 characters + ".tmp".
_TEMPORARY = r"[a-z0-9_]{8}\.tmp"


def _locked_temporary(folder: Path, name: str) -> tuple[int, str]:
    """A new temporary file for `name` in `folder`, locked (flock) for as long as this process
    holds it open, so that `remove_stale_temporaries_of` can tell it from a dead writer's."""
    while True:
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)
        if fcntl is None:
            return fd, tmp
        fcntl.flock(fd, fcntl.LOCK_EX)  # waits while a cleaner looks at it (microseconds)
        if os.fstat(fd).st_nlink:
            return fd, tmp
        os.close(fd)  # a cleaner took it for a dead writer's between mkstemp and flock


def remove_stale_temporaries_of(path: PathLike) -> int:
    """Delete the temporaries that writers of `path` killed mid-write left beside it
    (``.NAME.XXXXXXXX.tmp``, by `write_file`), leaving those a live writer holds; how many."""
    if fcntl is None:  # pragma: no cover - Windows: no way to tell a live writer's
        return 0
    target = Path(os.path.realpath(path))
    pattern = re.compile(re.escape(f".{target.name}.") + _TEMPORARY)
    removed = 0
    try:
        entries = [e for e in os.scandir(target.parent) if pattern.fullmatch(e.name)]
    except OSError:
        return 0
    for entry in entries:
        try:
            fd = os.open(entry.path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # fails while its writer lives
            if stat.S_ISREG(os.fstat(fd).st_mode) and os.fstat(fd).st_ino == os.lstat(entry.path).st_ino:
                os.unlink(entry.path)
                removed += 1
        except OSError:
            pass
        finally:
            os.close(fd)
    return removed


def _write(fh: BinaryIO, data: bytes | Callable[[BinaryIO], None]) -> None:
    if callable(data):
        data(fh)
    else:
        fh.write(data)


def _naming(exc: OSError, path: Path) -> OSError:
    """`exc` again, of the same type, naming `path` (not a temporary beside it)."""
    return type(exc)(exc.errno, exc.strerror, str(path)) if exc.errno else exc


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _new_file_mode(path: Path) -> int:
    """The mode an ordinary new file gets here (0666 less the umask), or the existing file's."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return 0o666 & ~_umask()


@contextmanager
def staged_folder(folder: str | Path) -> Iterator[Path]:
    """Write a set of files all or nothing: yields a new temporary folder beside `folder` to
    write them into. When the block ends without an error they move into `folder` (made, with
    its parents, if missing); else the temporary folder is deleted, and so are the parents
    made for it, so nothing new is left behind."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise GlphongError(f"{folder}: expected a folder, got a file")
    parent = folder.parent
    made = [p for p in (parent, *parent.parents) if not p.exists()]  # deepest first
    try:
        parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp", dir=parent))
    except OSError as exc:
        raise _naming(exc, folder) from None
    in_block = True
    try:
        yield stage
        in_block = False
        if folder.is_dir():
            for src in sorted(p for p in stage.rglob("*") if not p.is_dir()):
                target = folder / src.relative_to(stage)
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, target)
        else:
            os.chmod(stage, 0o777 & ~_umask())  # mkdtemp makes 0700; the folder is an ordinary one
            os.rename(stage, folder)
    except BaseException as exc:
        shutil.rmtree(stage, ignore_errors=True)
        for p in made:
            try:
                p.rmdir()
            except OSError:
                break
        # Errors name the folder the caller gave, never the temporary one.
        if isinstance(exc, OSError) and not in_block:
            raise _naming(exc, folder) from None
        if isinstance(exc, GlphongError) and str(stage) in str(exc):
            raise GlphongError(str(exc).replace(str(stage), str(folder))) from None
        raise
    shutil.rmtree(stage, ignore_errors=True)  # what is left of it once its files moved
