"""What a batch writes: PNG frames (a fast encoder), atomic files, transforms.json, the manifest.

Every file appears complete or not at all: it is written under a temporary name beside its
place and renamed there, so a stopped run leaves only whole files and `--resume` can trust
what it finds.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import struct
import zlib
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import GlphongError, InvalidValueError

#: The compression level a batch's PNGs get unless told otherwise. Measured on 512 x 512 orbit
#: frames of the course scene (bench/batch.py prints the table): zlib level 1 encodes in about
#: 2.9 ms to 67 KB (Pillow's default settings: 11 ms, 55 KB; zlib level 6: 7 ms, 59 KB), ISA-L
#: level 1 in about 0.8 ms to 64 KB; level 0 stores the pixels (768 KB files).
DEFAULT_PNG_LEVEL = 1


def _isal_deflate():
    """ISA-L's zlib-compatible compress (``pip install isal``, in glphong's ``batch`` extra), or
    None. Its levels 1-3 write standard zlib streams several times faster than zlib's own."""
    try:
        from isal import isal_zlib
    except ImportError:
        return None
    return isal_zlib.compress


_isal_compress = _isal_deflate()


def deflate(data, level: int) -> bytes:
    """`data` as a zlib stream at `level` (0-9): through ISA-L for levels 1-3 where it is
    installed, else zlib. Both release the GIL while they work."""
    if 1 <= level <= 3 and _isal_compress is not None:
        return _isal_compress(data, level)
    return zlib.compress(data, level)


def deflate_library() -> str:
    """Which library `deflate` uses for the default level: "isal" or "zlib"."""
    return "isal" if _isal_compress is not None else "zlib"


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IEND = struct.pack(">I", 0) + b"IEND" + struct.pack(">I", zlib.crc32(b"IEND"))


# -- PNG ------------------------------------------------------------------------------------------


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))


def encode_png_rgb(pixels: np.ndarray, level: int = DEFAULT_PNG_LEVEL) -> bytes:
    """The bytes of a standard 8-bit RGB PNG of `pixels` ((H, W, 3) uint8, row 0 on top), or
    of an RGBA one (straight alpha) of (H, W, 4) uint8 pixels.

    Every row uses PNG filter 2 (Up: each byte minus the byte above it), computed in one
    NumPy pass, and the rows are deflated at `level` (0-9; see `deflate`) without the GIL:
    several frames encode in parallel on threads. Pillow's encoder chooses a filter per row,
    which costs more than the deflate itself; on rendered frames Up alone compresses as well
    as Sub and better than none (bench/batch.py --png-levels)."""
    if not (
        isinstance(pixels, np.ndarray)
        and pixels.dtype == np.uint8
        and pixels.ndim == 3
        and pixels.shape[2] in (3, 4)
    ):
        raise InvalidValueError(
            f"pixels: expected a uint8 array of shape (H, W, 3) or (H, W, 4), got "
            f"{getattr(pixels, 'dtype', type(pixels).__name__)} of shape "
            f"{getattr(pixels, 'shape', '?')}"
        )
    if not (isinstance(level, int) and 0 <= level <= 9):
        raise InvalidValueError(f"png level: expected an integer 0-9, got {level!r}")
    h, w, c = pixels.shape
    rows = np.empty((h, w * c + 1), np.uint8)
    rows[:, 0] = 2
    flat = np.ascontiguousarray(pixels).reshape(h, w * c)
    rows[0, 1:] = flat[0]  # the row above the first is zeros
    np.subtract(flat[1:], flat[:-1], out=rows[1:, 1:])  # uint8 arithmetic wraps mod 256
    return png_bytes(rows, w, 8, 2 if c == 3 else 6, level)  # colour type RGB, RGBA


def png_bytes(rows: np.ndarray, width: int, bits: int, colour_type: int, level: int) -> bytes:
    """A PNG of `rows` ((H, B) uint8: each row's filter byte, then its filtered bytes) of
    `width` pixels of `bits` bits a channel and PNG `colour_type` (0 grey, 2 RGB, 6 RGBA),
    deflated at `level` (`deflate`)."""
    header = struct.pack(">IIBBBBB", width, rows.shape[0], bits, colour_type, 0, 0, 0)
    return b"".join(
        (_PNG_SIGNATURE, _chunk(b"IHDR", header), _chunk(b"IDAT", deflate(rows.data, level)), _IEND)
    )


def png_complete(path: Path) -> bool:
    """Whether `path` is a whole PNG file: the signature, then chunks whose lengths and CRCs
    hold, IHDR first and IEND last at the end of the file. Nothing is decoded: one read and
    a CRC-32 of each chunk (0.24 ms for a noisy 512 x 512 frame of 600 KB)."""
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError:
        return False
    if not data.startswith(_PNG_SIGNATURE) or not data.endswith(_IEND):
        return False
    view = memoryview(data)
    pos, first = len(_PNG_SIGNATURE), True
    while pos + 12 <= len(data):
        (length,) = struct.unpack_from(">I", data, pos)
        end = pos + 12 + length
        if end > len(data):
            return False
        kind = view[pos + 4 : pos + 8]
        if first and kind != b"IHDR":
            return False
        (crc,) = struct.unpack_from(">I", data, end - 4)
        if zlib.crc32(view[pos + 4 : end - 4]) != crc:
            return False
        if kind == b"IEND":
            return end == len(data)
        pos, first = end, False
    return False


# -- files ----------------------------------------------------------------------------------------


def _temporary_name(path: Path) -> Path:
    """A name beside `path` as `TEMPORARY_NAME` says (8 random hexadecimal digits)."""
    return path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")


def _temporary(path: Path) -> tuple[int, Path]:
    """A new file beside `path` named as `TEMPORARY_NAME` says, opened for writing."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = _temporary_name(path)
        try:
            return os.open(tmp, flags, 0o600), tmp
        except FileExistsError:  # another writer's temporary of the same name: draw again
            continue
    raise FileExistsError(f"no free temporary name beside {path}")


def write_atomic(path: Path, data: bytes, mode: int = 0o644) -> None:
    """Write `data` at `path` all or nothing (a temporary file beside it, then a rename)."""
    tmp = None
    try:
        fd, tmp = _temporary(path)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            os.fchmod(fd, mode)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        if isinstance(exc, OSError):
            raise GlphongError(f"{path}: cannot write: {exc.strerror or exc}") from exc
        raise


class FolderWriter:
    """``write(rel, data)``: the files of one model's folder, each written atomically
    (`write_atomic`), their folders made as needed. ``link(rel, other)`` makes `other` a
    hard link to the file `rel` already written, atomically too; False where the file
    system has no hard links (the caller then writes the bytes again)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self._made: set[Path] = set()

    def _path(self, rel: str) -> Path:
        path = self.folder / rel
        if path.parent not in self._made:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._made.add(path.parent)
        return path

    def __call__(self, rel: str, data: bytes) -> None:
        write_atomic(self._path(rel), data)

    def link(self, rel: str, other: str) -> bool:
        path = self._path(other)
        tmp = _temporary_name(path)
        try:
            os.link(self.folder / rel, tmp)
        except OSError:
            return False
        try:
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        return True


#: The names `write_atomic` gives its temporaries: ``.NAME.XXXXXXXX.tmp`` for NAME the file
#: being written (8 random hexadecimal digits).
TEMPORARY_NAME = re.compile(r"\..+\.[a-z0-9_]+\.tmp")


def remove_stale_temporaries(folder: Path) -> int:
    """Delete the temporaries of `write_atomic` (`TEMPORARY_NAME`) that a killed run left in
    `folder` and in the folders directly inside it (a model's images/, depth/, ...); how
    many were removed. Nothing else is touched, and nothing outside `folder`. The caller
    makes sure no live writer uses the folder (`folders.FolderLock`)."""
    removed = 0
    if not folder.is_dir() or folder.is_symlink():
        return removed
    for sub in [folder, *(p for p in folder.iterdir() if p.is_dir() and not p.is_symlink())]:
        for p in sub.iterdir():
            if TEMPORARY_NAME.fullmatch(p.name) and p.is_file() and not p.is_symlink():
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
                    removed += 1
    return removed


def write_json(path: Path, doc) -> None:
    write_atomic(path, (json.dumps(doc, indent=1) + "\n").encode())


# -- the manifest ---------------------------------------------------------------------------------


def append_manifest(path: Path, record: dict) -> None:
    """Append one model's line to `path` and flush it to disk (one write of one whole line)."""
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(record) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def read_manifest(path: Path) -> dict[str, dict]:
    """The manifest's records by output folder, the last line for each folder winning (a
    resumed run appends a model's line again). A torn last line (a crash mid-write) is skipped."""
    records: dict[str, dict] = {}
    if not path.is_file():
        return records
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict) and "output" in record:
            records[record["output"]] = record
    return records


def write_manifest(path: Path, records: Iterable[dict]) -> None:
    """Replace `path` with these records, one line each (atomically)."""
    write_atomic(path, "".join(json.dumps(r) + "\n" for r in records).encode())


def merge_manifests(folder: Path) -> list[dict] | None:
    """Join the shard manifests in `folder` (``manifest-K-of-N.jsonl``) and any existing
    ``manifest.jsonl`` into ``manifest.jsonl``, one line per model folder; the records, or
    None when there are none. Raises where a shard of N is missing."""
    import re

    shards = {}
    for p in folder.glob("manifest-*-of-*.jsonl"):
        m = re.fullmatch(r"manifest-(\d+)-of-(\d+)\.jsonl", p.name)
        if m:
            shards[(int(m.group(1)), int(m.group(2)))] = p
    if not shards:
        return None
    counts = {n for _, n in shards}
    if len(counts) != 1:
        splits = ", ".join(sorted(map(str, counts)))
        raise GlphongError(
            f"{folder}: shard manifests of different splits ({splits} shards); merge one split at a time"
        )
    n = counts.pop()
    missing = [k for k in range(n) if (k, n) not in shards]
    if missing:
        raise GlphongError(
            f"{folder}: shard(s) {', '.join(map(str, missing))} of {n} have no manifest "
            f"yet (manifest-K-of-{n}.jsonl); run them, then merge"
        )
    records = read_manifest(folder / "manifest.jsonl")
    for k in range(n):
        records.update(read_manifest(shards[(k, n)]))
    merged = sorted(records.values(), key=lambda r: r["output"])
    write_manifest(folder / "manifest.jsonl", merged)
    return merged
