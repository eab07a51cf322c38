"""The output folder of a batch: one live batch at a time, and every path kept inside it.

- Model folder names come from file names, so they are made safe (`safe_name`: no leading
  dot, hence never ``..``, no separators or control characters) and every model folder is
  checked to lie directly inside the output folder once links are resolved (`model_folder`).
- A batch holds a lock on the output folder while it runs (`FolderLock`, ``fcntl.flock`` of
  ``.glphong-batch.lock`` in it): a second batch on the same folder (the same shard) stops
  with an error instead of mixing its files and its manifest with the first's. Shards of one
  split may run at once (each locks its own manifest; a batch without --shard locks them all
  out). The lock goes with the process, however it ends, so a killed run never blocks the
  next; the lock files stay in the folder.
- Because no other batch writes there, the temporaries a model's folder holds when the model
  starts were left by a run that was killed, and are removed (`writing.remove_stale_temporaries`).
"""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path

from ..errors import GlphongError, InvalidValueError

#: The lock file of a batch's output folder (and, for shard K of N, ``.manifest-K-of-N.jsonl.lock``).
LOCK_NAME = ".glphong-batch.lock"
#: Longest model folder name kept, in characters (file systems allow 255 bytes).
MAX_NAME = 120
_UNSAFE = re.compile(r'[\x00-\x1f\x7f/\\:*?"<>|]')
_MANIFEST = re.compile(r"manifest(-\d+-of-\d+)?\.jsonl", re.IGNORECASE)


def safe_name(stem: str) -> str:
    """`stem` (a model file's name without its suffix) as a folder name that stays inside the
    output folder and is not hidden: separators, control characters and characters Windows
    refuses become ``_``, leading dots and trailing dots and spaces are dropped, a name the
    batch writes itself (``manifest.jsonl``) gets ``_`` added; "model" where nothing is left."""
    name = _UNSAFE.sub("_", stem).lstrip(".").rstrip(". ")[:MAX_NAME].rstrip(". ")
    if _MANIFEST.fullmatch(name):
        name += "_"
    return name or "model"


def inside(root: Path, path: Path) -> bool:
    """Whether `path`, links resolved, lies inside the folder `root` (not `root` itself)."""
    real_root = os.path.realpath(root)
    real = os.path.realpath(path)
    return real != real_root and os.path.commonpath([real_root, real]) == real_root


def model_folder(out_dir: str | os.PathLike, name: str) -> Path:
    """out_dir/name, the folder of a model, checked to be a folder directly inside `out_dir`
    (links resolved): `name` one safe path component."""
    folder = Path(out_dir) / name
    if (
        not isinstance(name, str)
        or name != safe_name(name)
        or not inside(Path(out_dir), folder)
        or Path(os.path.realpath(folder)).parent != Path(os.path.realpath(out_dir))
    ):
        raise InvalidValueError(
            f"name: expected a model folder name inside the output folder {str(out_dir)!r}, got {name!r}"
        )
    return folder


class FolderLock:
    """The lock of a batch on its output folder `folder` (see the module's docstring); `shard`
    (K, N) or None. Use as a context manager; raises `GlphongError` naming the folder where
    another live batch holds it. Where fcntl does not exist (Windows) nothing is locked."""

    def __init__(self, folder: Path, shard: tuple[int, int] | None = None):
        self.folder = Path(folder)
        self.shard = shard
        self.fds: list[int] = []

    def __enter__(self) -> FolderLock:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows
            return self
        locks = [(LOCK_NAME, fcntl.LOCK_EX if self.shard is None else fcntl.LOCK_SH)]
        if self.shard is not None:
            k, n = self.shard
            locks.append((f".manifest-{k}-of-{n}.jsonl.lock", fcntl.LOCK_EX))
        try:
            for name, kind in locks:
                path = self.folder / name
                try:
                    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
                except OSError as exc:
                    raise GlphongError(f"-o/--output: cannot lock {path}: {exc.strerror or exc}") from None
                self.fds.append(fd)
                try:
                    fcntl.flock(fd, kind | fcntl.LOCK_NB)
                except BlockingIOError:
                    holder = _read_pid(fd)
                    raise GlphongError(
                        f"-o/--output: expected a folder no other batch is writing to, got "
                        f"{str(self.folder)!r}, in use by a running glphong batch"
                        + (f" (process {holder})" if holder else "")
                        + "; wait for it to end, or choose another folder"
                    ) from None
                with contextlib.suppress(OSError):  # who holds it alone; nobody for a shared lock
                    os.ftruncate(fd, 0)
                    if kind == fcntl.LOCK_EX:
                        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        for fd in self.fds:
            with contextlib.suppress(OSError):
                os.close(fd)  # closing the file releases its lock
        self.fds.clear()


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None
