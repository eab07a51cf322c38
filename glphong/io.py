"""Reading mesh files (through `glphong.readers`) and course ``.npy`` scenes, their default framing,
and writing image files. `glphong.loader.load_scene` reads any scene input by its suffix. The
writers and readers of depth, normal and id maps live in `glphong.channels`."""

from __future__ import annotations

import math
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO, Callable, NamedTuple, Union

import numpy as np

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

from . import validate as _v
from .errors import (
    GlphongError,
    InvalidTypeError,
    InvalidValueError,
    SceneFileError,
    SceneFileNotFoundError,
    out_of_memory,
)
from .normals import face_normals
from .readers.course import read_npy
from .scene import Camera, Material, Mesh, Object, PointLight, Scene, _is_trimesh_scene, as_mesh
from .scene import default_lights as camera_lights

if TYPE_CHECKING:
    from .readers.gltf import FileCamera

PathLike = Union[str, os.PathLike]
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


# -- images ---------------------------------------------------------------------------------------

#: Image formats by file suffix, as Pillow names them.
IMAGE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".webp": "WEBP"}


#: Pixels converted at once by `to_uint8` and `gamma_encode` (their float64 temporaries
#: stay near 25 MB at any image size).
CHUNK_PIXELS = 1 << 20


def _image_array(image) -> np.ndarray:
    """`image` checked as an (H, W, 3) non-empty array of numbers: uint8 as it is, anything
    else without a copy where it is a NumPy array already (values are checked, not converted:
    a whole-frame float64 copy of a large frame would take 24 bytes a pixel)."""
    if isinstance(image, np.ndarray) and (image.dtype == np.uint8 or np.issubdtype(image.dtype, np.floating)):
        arr = image
    else:
        arr = _v.as_array("image", image, ("H", "W", 3), dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InvalidValueError(f"image: expected shape (H, W, 3), got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidValueError(f"image: expected a non-empty image, got shape {arr.shape}")
    if arr.dtype == np.uint8:
        return arr
    lo, hi = arr.min(), arr.max()  # NaN propagates; no temporaries the size of the image
    if not (np.isfinite(lo) and np.isfinite(hi)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InvalidValueError(f"image: expected finite numbers, got {bad} NaN or infinite value(s)")
    if lo < 0 or hi > 1:
        raise InvalidValueError(f"image: expected values in [0, 1], got {lo:g} to {hi:g}")
    return arr


def _quantised(arr: np.ndarray, curve: Callable[[np.ndarray], None] | None = None) -> np.ndarray:
    """uint8 round(255 * curve(I)) of `arr` (H, W, 3), a band of rows at a time, each band
    in one reused float64 buffer (`curve` changes it in place)."""
    h, w = arr.shape[:2]
    try:
        out = np.empty((h, w, 3), np.uint8)
        step = max(1, min(h, CHUNK_PIXELS // w))
        buffer = np.empty((step, w, 3))
        for r in range(0, h, step):
            band = buffer[: min(step, h - r)]
            band[...] = arr[r : r + step]
            if curve is not None:
                curve(band)
            band *= 255.0
            np.rint(band, out=band)
            out[r : r + step] = band
    except MemoryError:
        raise out_of_memory("convert the image to 8 bits", w, h, "uint8", 1) from None
    return out


def to_uint8(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) floats in [0, 1] to uint8 with value = round(255 * I) (docs/conventions.md section 4); a
    uint8 image is returned as it is. Converted a band of rows at a time: no float64 copy of
    the whole image."""
    arr = _image_array(image)
    return arr if arr.dtype == np.uint8 else _quantised(arr)


def gamma_encode(image: np.ndarray, gamma: float) -> np.ndarray:
    """``I ** (1 / gamma)`` of `image` ((H, W, 3) floats in [0, 1], or uint8 read as
    value/255), as uint8: the power is taken on the floats and quantised once, so a dark
    ramp keeps its levels."""
    gamma = _v.real("gamma", gamma, low=0, low_open=True)
    arr = _image_array(image)
    from_bytes = arr.dtype == np.uint8

    def curve(band: np.ndarray) -> None:
        if from_bytes:
            band /= 255.0
        np.power(band, 1.0 / gamma, out=band)

    return _quantised(arr, curve)


def encode_image(image: np.ndarray, format: str = "PNG", *, quality: int | None = None) -> bytes:
    """The bytes of an 8-bit RGB image file of `image` ((H, W, 3) float in [0, 1], or uint8)
    in `format` ("PNG", "JPEG" or "WEBP"); `quality` (1..100) for JPEG and WebP."""
    import io as _io

    buf = _io.BytesIO()
    _encoder(image, format, quality)(buf)
    return buf.getvalue()


def _encoder(image: np.ndarray, format: str, quality: int | None) -> Callable[[BinaryIO], None]:
    """Validates everything now; returns ``write(file)`` that encodes `image` into a file."""
    from PIL import Image

    _v.choice("format", format, tuple(sorted(set(IMAGE_FORMATS.values()))))
    options = {}
    if quality is not None:
        if format == "PNG":
            raise InvalidValueError("quality: applies to JPEG and WebP, not to a PNG")
        options["quality"] = _v.integer("quality", quality, low=1, high=100)
    pixels = to_uint8(image)
    try:
        picture = Image.fromarray(np.ascontiguousarray(pixels), "RGB")  # no copy of a C-ordered one
    except MemoryError:
        h, w = pixels.shape[:2]
        raise out_of_memory(f"encode the image as {format}", w, h, "uint8", 1) from None
    return lambda fh: picture.save(fh, format=format, **options)


def encode_png(image: np.ndarray) -> bytes:
    """The bytes of an 8-bit RGB PNG of `image` ((H, W, 3) float in [0, 1], or uint8)."""
    return encode_image(image, "PNG")


def image_format(path: PathLike, name: str = "path") -> str:
    """The image format (`IMAGE_FORMATS`) that `path`'s suffix names; refuses any other."""
    suffix = Path(os.fspath(path)).suffix.lower()
    if suffix not in IMAGE_FORMATS:
        raise InvalidValueError(
            f"{name}: expected an image file name ending in "
            f"{', '.join(IMAGE_FORMATS)}, got {os.fspath(path)!r}"
        )
    return IMAGE_FORMATS[suffix]


def save_png(
    image: np.ndarray,
    path: PathLike,
    *,
    gamma: float | None = None,
    alpha: np.ndarray | None = None,
    premultiplied: bool = False,
) -> Path:
    """Write `image` ((H, W, 3) float in [0, 1], or uint8) as an 8-bit RGB PNG at `path`,
    whatever its suffix (`save_image` follows the suffix); an (H, W, 4) image, or one given
    `alpha` ((H, W) in [0, 1]), as an RGBA PNG (`rgba_pixels`: straight
    alpha; `premultiplied` colour is divided back).

    Written as `write_file` writes (atomically for a regular file). `gamma`, if given,
    encodes ``I ** (1 / gamma)`` of the floats before quantising; none is applied by default.
    """
    shape: tuple = getattr(image, "shape", ())
    if alpha is not None or (len(shape) == 3 and shape[2] == 4):
        return save_rgba(image, path, alpha=alpha, premultiplied=premultiplied, gamma=gamma)
    pixels = to_uint8(image) if gamma is None else gamma_encode(image, gamma)  # validates first
    return write_file(path, _encoder(pixels, "PNG", None), what="PNG")


def rgba_pixels(image, alpha=None, *, premultiplied: bool = False, gamma: float | None = None) -> np.ndarray:
    """(H, W, 4) uint8 of an RGBA PNG: `image` (H, W, 4) floats in [0, 1] or uint8, or
    (H, W, 3) with `alpha` (H, W) in [0, 1] (uint8 read as 0..255). `premultiplied`: the
    colour is already multiplied by alpha (what a renderer gives over a black transparent
    background); it is divided back, as a PNG holds straight alpha. `gamma` encodes the colour
    as ``I ** (1 / gamma)``; alpha is never gamma-encoded."""
    arr = _v.to_numpy("image", image, "an image of shape (H, W, 3) or (H, W, 4)")
    channels = arr.shape[2] if arr.ndim == 3 else None
    if channels == 4 and alpha is not None:
        raise InvalidValueError(
            "alpha: the image (H, W, 4) carries its own alpha; give alpha= with an (H, W, 3) image only"
        )
    if channels not in (3, 4):
        raise InvalidValueError(
            f"image: expected shape (H, W, 3) with alpha=, or (H, W, 4), got shape {arr.shape}"
        )
    if channels == 4:
        color, a = arr[..., :3], arr[..., 3]
    else:
        if alpha is None:
            raise InvalidValueError(
                "alpha: expected an (H, W) alpha map for an RGBA PNG of an (H, W, 3) image, got None"
            )
        color, a = arr, _v.numeric("alpha", alpha, "an alpha map of shape (H, W)")
        if a.shape != arr.shape[:2]:
            raise InvalidValueError(
                f"alpha: expected shape {arr.shape[:2]} like the image, got shape {a.shape}"
            )
    to_uint8(np.ascontiguousarray(color))  # checks the colour: finite, in [0, 1] (or uint8)
    floats = np.asarray(color, np.float64) / (255.0 if color.dtype == np.uint8 else 1.0)
    a = np.asarray(a)
    if a.dtype == np.uint8:
        a_f = a / 255.0
    else:
        a_f = np.asarray(a, np.float64)
        if not np.all(np.isfinite(a_f)):
            raise InvalidValueError(
                f"alpha: expected values in [0, 1], got "
                f"{int(np.count_nonzero(~np.isfinite(a_f)))} NaN or infinite value(s)"
            )
        if a_f.min() < 0 or a_f.max() > 1:
            raise InvalidValueError(f"alpha: expected values in [0, 1], got {a_f.min():g} to {a_f.max():g}")
    if premultiplied:
        covered = a_f > 0
        floats[covered] = np.clip(floats[covered] / a_f[covered, None], 0.0, 1.0)
    if gamma is not None:
        floats = floats ** (1.0 / _v.real("gamma", gamma, low=0, low_open=True))
    color8 = np.rint(floats * 255.0).astype(np.uint8)
    alpha8 = np.rint(a_f * 255.0).astype(np.uint8)
    return np.concatenate([color8, alpha8[..., None]], axis=2)


def save_rgba(
    image, path: PathLike, *, alpha=None, premultiplied: bool = False, gamma: float | None = None
) -> Path:
    """Write an 8-bit RGBA PNG at `path` (as `rgba_pixels` makes it): alpha 0 exactly where
    `alpha` rounds to 0. `save_png` calls this for an (H, W, 4) image or given `alpha`."""
    pixels = rgba_pixels(image, alpha, premultiplied=premultiplied, gamma=gamma)
    from PIL import Image

    picture = Image.fromarray(np.ascontiguousarray(pixels), "RGBA")
    return write_file(path, lambda fh: picture.save(fh, format="PNG"), what="PNG")


def save_image(
    image: np.ndarray, path: PathLike, *, gamma: float | None = None, quality: int | None = None
) -> Path:
    """Write `image` ((H, W, 3) float in [0, 1], or uint8) in the format `path`'s suffix
    names: .png, .jpg / .jpeg (JPEG, `quality` 1..100, Pillow's 75 by default) or .webp;
    another suffix is refused. Written as `write_file` writes; `gamma` as in `save_png`."""
    fmt = image_format(path) if isinstance(path, (str, os.PathLike)) else "PNG"
    pixels = to_uint8(image) if gamma is None else gamma_encode(image, gamma)
    return write_file(path, _encoder(pixels, fmt, quality), what=fmt)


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


# -- scenes ---------------------------------------------------------------------------------------

#: The crease angle mesh files load with, in degrees (`Mesh`'s crease_angle).
DEFAULT_CREASE_ANGLE = 60.0


def load_objects(
    path: PathLike, *, crease_angle: float | None = DEFAULT_CREASE_ANGLE
) -> tuple[tuple[Object, ...], FileCamera | None]:
    """The objects of a mesh file, and its camera where it holds one (glTF): a glTF or GLB
    file's node tree (`glphong.readers.gltf`), an OBJ's material groups with their MTL
    (`glphong.readers.obj`), one object for PLY, STL and OFF (two-sided: docs/conventions.md section 9).
    A mesh placed by several nodes is one `Mesh` in several Objects. Meshes without normals in
    the file are merged and split at `crease_angle` (`load_mesh`). Errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise SceneFileNotFoundError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in (".gltf", ".glb", ".obj"):
        from .readers.meshes import MESH_FILE_MATERIAL

        return (Object(_single_mesh(path, crease_angle), MESH_FILE_MATERIAL),), None
    if suffix == ".obj":
        from .readers.obj import check_obj_indices

        check_obj_indices(path)
    try:
        from .readers.files import load_trimesh

        loaded = load_trimesh(path)
    except Exception as exc:  # trimesh raises many types for a corrupt file
        raise SceneFileError(f"{path}: cannot read the mesh ({_one_line(exc)})") from None
    parts = loaded.geometry.values() if hasattr(loaded, "graph") else [loaded]
    if not any(
        len(faces) > 0 for faces in (getattr(part, "faces", None) for part in parts) if faces is not None
    ):
        raise SceneFileError(f"{path}: holds no triangles")
    camera = None
    try:
        if suffix in (".gltf", ".glb"):
            from .readers.gltf import GltfError, read_gltf

            try:
                contents = read_gltf(path, loaded)
            except GltfError as exc:
                raise SceneFileError(f"{path}: {exc}") from None
            objects, camera = contents.objects, contents.camera
        elif suffix == ".obj":
            from .readers.obj import read_obj

            objects = read_obj(path, loaded)
            if not _has_vertex_normals(path):
                objects = _smoothed(objects, crease_angle)
        else:
            objects = from_trimesh_scene(loaded)
    except (SceneFileError, SceneFileNotFoundError):
        raise
    except GlphongError as exc:
        raise SceneFileError(f"{path}: {exc}") from None
    except (
        IndexError,
        KeyError,
        TypeError,
        ValueError,
        OverflowError,
        ZeroDivisionError,
        RecursionError,
    ) as exc:
        # what trimesh kept of a corrupt file that the readers' own checks did not catch
        raise SceneFileError(f"{path}: cannot read the mesh ({_one_line(exc)})") from None
    return objects, camera


def _one_line(exc: BaseException) -> str:
    """`exc` as "Type: message" on one line (trimesh's messages may span several)."""
    text = " ".join(str(exc).split())
    if len(text) > 300:
        text = text[:297] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def load_mesh(path: PathLike, *, crease_angle: float | None = DEFAULT_CREASE_ANGLE) -> Mesh:
    """A `Mesh` from a mesh file of one object, with its vertex colours and uv where the file
    has them; a glTF node's transform is applied to the vertices. A file of several objects
    is an error: `load_objects` (or `glphong.load_scene`) gives them.

    Where the file carries no vertex normals (STL always; OBJ, PLY, OFF without them), its
    coincident vertices are merged first (`merge_vertices`: equal position, colour and
    texture coordinate), so that faces share them and shade smooth; then vertices are split
    where faces meet at more than `crease_angle` degrees (None: never). A PLY or OFF file
    whose header promises more vertices or faces than it holds is an error."""
    path = Path(path)
    objects, _ = load_objects(path, crease_angle=crease_angle)
    if len(objects) != 1:
        raise SceneFileError(
            f"{path}: holds {len(objects)} objects, expected one mesh; glphong.load_scene reads them all"
        )
    obj = objects[0]
    mesh = obj.mesh
    m = np.asarray(obj.transform)
    if np.array_equal(m, np.eye(4)):
        return mesh
    normals = mesh.normals @ obj.normal_matrix.T
    return Mesh(
        mesh.vertices @ m[:3, :3].T + m[:3, 3],
        mesh.faces,
        colors=mesh.colors,
        normals=normals,
        uv=mesh.uv,
    )


def _single_mesh(path: Path, crease_angle: float | None) -> Mesh:
    """The Mesh of a PLY, STL or OFF file (`load_mesh` says how)."""
    header = _declared_counts(path)
    try:
        import trimesh

        from .readers.files import load_trimesh

        loaded = load_trimesh(path)
        if hasattr(loaded, "geometry"):  # a trimesh.Scene: one geometry as it is, several joined
            parts = [g for g in loaded.geometry.values() if getattr(g, "faces", None) is not None]
            loaded = parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)
    except Exception as exc:  # trimesh raises many types for a corrupt file
        raise SceneFileError(f"{path}: cannot read the mesh ({_one_line(exc)})") from None
    faces = getattr(loaded, "faces", None)
    vertices = getattr(loaded, "vertices", None)
    if faces is None or vertices is None or len(faces) == 0 or len(vertices) == 0:
        raise SceneFileError(f"{path}: holds no triangles")
    for what, have in (("vertices", len(vertices)), ("faces", len(faces))):
        promised = header.get(what)
        if promised is not None and have < promised:
            raise SceneFileError(
                f"{path}: the header promises {promised} {what}, the file holds {have}: truncated or corrupt"
            )
    _check_faces(path, np.asarray(faces), len(vertices))
    colors = None
    visual = getattr(loaded, "visual", None)
    if visual is not None and getattr(visual, "kind", None) == "vertex":
        vc = np.asarray(visual.vertex_colors, dtype=np.uint8)  # RGBA: Mesh drops the alpha
        if vc.shape[0] == len(vertices):
            colors = vc
    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces)
    per_face = _face_colors(path, visual, len(faces))
    if per_face is not None and colors is None:
        from .face_colors import split_face_colors

        source, faces, colors = split_face_colors(faces, per_face)
        vertices = vertices[source]
    if not _has_vertex_normals(path):
        attributes = [a for a in (colors, _uv(visual, len(vertices))) if a is not None]
        vertices, faces, merged = merge_vertices(vertices, faces, *attributes)
        colors = merged[0] if colors is not None else None
    area = np.linalg.norm(
        face_normals(
            vertices, faces.astype(np.int64, copy=False) if np.issubdtype(faces.dtype, np.integer) else faces
        ),
        axis=1,
    )
    if not np.any(area > 0):
        raise SceneFileError(
            f"{path}: all {len(faces)} faces are degenerate (zero area: collinear "
            f"or coincident corners), nothing to draw"
        )
    try:
        return Mesh(vertices, faces, colors=colors, crease_angle=crease_angle)
    except GlphongError as exc:
        raise SceneFileError(f"{path}: {exc}") from None


def _face_colors(path: Path, visual, n_faces: int) -> np.ndarray | None:
    """(F, 3) per-face RGB of a PLY (as trimesh reads it) or OFF file (read here: trimesh drops
    them), or None."""
    if getattr(visual, "kind", None) == "face":
        rgb = np.asarray(visual.face_colors)[:, :3]
    elif path.suffix.lower() == ".off":
        from .readers.off import off_face_colors

        found = off_face_colors(path)
        if found is None:
            return None
        rgb = found
    else:
        return None
    return rgb if len(rgb) == n_faces else None


def _check_faces(path: Path, faces: np.ndarray, n_vertices: int) -> None:
    """A mesh file's faces as (F, 3) indices of its `n_vertices` vertices, or a SceneFileError
    naming the first face that is not."""
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise SceneFileError(f"{path}: expected faces of 3 vertex indices, got {_describe_faces(faces)}")
    bad = np.flatnonzero(((faces < 0) | (faces >= n_vertices)).any(axis=1))
    if bad.size:
        face = faces[bad[0]]
        wrong = int(face[(face < 0) | (face >= n_vertices)][0])
        raise SceneFileError(
            f"{path}: face {int(bad[0])} uses vertex {wrong}, expected indices 0 to {n_vertices - 1} "
            f"(the file has {n_vertices} vertices; {bad.size} face(s) out of range)"
        )


def _describe_faces(faces: np.ndarray) -> str:
    return f"an array of shape {faces.shape} and dtype {faces.dtype}"


def _smoothed(objects: tuple[Object, ...], crease_angle: float | None) -> tuple[Object, ...]:
    """Objects whose meshes (without normals from the file) are merged and split at
    `crease_angle` as `load_mesh` does; a mesh shared by several objects stays shared."""
    done: dict = {}
    out = []
    for obj in objects:
        mesh = obj.mesh
        if id(mesh) not in done:
            attributes = [a for a in (mesh.colors, mesh.uv) if a is not None]
            vertices, faces, merged = merge_vertices(mesh.vertices, mesh.faces, *attributes)
            colors = merged.pop(0) if mesh.colors is not None else None
            uv = merged.pop(0) if mesh.uv is not None else None
            area = np.linalg.norm(face_normals(vertices, faces), axis=1)
            if not np.any(area > 0):
                raise InvalidValueError(
                    f"all {len(faces)} faces are degenerate (zero area: collinear "
                    f"or coincident corners), nothing to draw"
                )
            done[id(mesh)] = Mesh(vertices, faces, colors=colors, uv=uv, crease_angle=crease_angle)
        out.append(replace(obj, mesh=done[id(mesh)]))
    return tuple(out)


def from_trimesh_scene(tm_scene) -> tuple[Object, ...]:
    """The `Object`s of a ``trimesh.Scene`` (or one ``trimesh.Trimesh``): one per node
    placing a triangle geometry, with its world transform and name; shared geometry stays one
    `Mesh`. See `glphong.readers.meshes.from_trimesh_scene`."""
    from .readers.meshes import from_trimesh_scene as convert

    return convert(tm_scene)


#: The longer side, in pixels, of a mesh file's picture where no size is asked for.
DEFAULT_SIDE = 512


def default_size(aspect: float | None) -> tuple[int, int]:
    """(width, height) of a picture `DEFAULT_SIDE` pixels on its longer side at `aspect`
    (width over height; None: square)."""
    if aspect is None or not aspect > 0:
        return DEFAULT_SIDE, DEFAULT_SIDE
    if aspect >= 1:
        return DEFAULT_SIDE, max(1, round(DEFAULT_SIDE / aspect))
    return max(1, round(DEFAULT_SIDE * aspect)), DEFAULT_SIDE


def mesh_file_scene(
    path: PathLike,
    width: int | None = None,
    height: int | None = None,
    crease_angle: float | None = DEFAULT_CREASE_ANGLE,
    *,
    fov_y: float | None = None,
) -> Scene:
    """The `Scene` of a mesh file (`load_objects`): seen from its own camera where it holds
    one, else framed by `default_camera` around all its objects (with `fov_y` degrees, 35 by
    default); lit by the camera-fixed rig `glphong.scene.default_lights` (it stays in front as
    the camera moves). A file of one untransformed mesh gives a one-mesh scene (its material
    is `scene.material`). width, height: the picture's size; None: `DEFAULT_SIDE` pixels on
    the longer side, at the aspect ratio the file's camera gives (glTF ``aspectRatio``), else
    square. A file camera keeps its place and its vertical field of view at any size (and
    takes `fov_y` where one is given)."""
    objects, file_camera = load_objects(path, crease_angle=crease_angle)
    if width is None or height is None:
        aspect = file_camera.aspect_ratio if file_camera is not None else None
        if width is not None:
            height = max(1, round(width / aspect)) if aspect else width
        elif height is not None:
            width = max(1, round(height * aspect)) if aspect else height
        else:
            width, height = default_size(aspect)
    framing = 35.0 if fov_y is None else fov_y
    one = objects[0] if len(objects) == 1 else None
    if one is not None and np.array_equal(np.asarray(one.transform), np.eye(4)):
        scene = framed_scene(
            one.mesh, width, height, lights=camera_lights(), material=one.material, fov_y=framing
        )
    else:
        scene = framed_scene(objects, width, height, lights=camera_lights(), fov_y=framing)
    if file_camera is not None:
        try:
            camera = file_camera.camera(width, height, scene.bounding_sphere()[0])
            if fov_y is not None and not camera.orthographic:
                camera = replace(camera, fov_y=fov_y)
            scene = replace(scene, camera=camera)
        except GlphongError as exc:
            raise SceneFileError(f"{path}: camera {file_camera.name or ''}: {exc}") from None
    return scene


def merge_vertices(vertices: np.ndarray, faces: np.ndarray, *attributes: np.ndarray):
    """Merge vertices that are exactly equal in position and in every per-vertex attribute
    (colours, texture coordinates: rows of arrays of length V), so a seam where those differ
    stays apart. Returns (vertices (V2, 3), faces (F, 3) re-indexed, [attributes, each V2
    rows]), the vertices in the order of their first appearance; unused vertices are kept."""
    v = np.asarray(vertices, dtype=np.float64)
    columns = [v] + [np.asarray(a).reshape(len(v), -1).astype(np.float64) for a in attributes]
    keys = np.ascontiguousarray(np.concatenate(columns, axis=1))
    rows = keys.view(np.dtype((np.void, keys.dtype.itemsize * keys.shape[1]))).ravel()
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    order = np.argsort(first)  # keep the file's vertex order
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    keep = first[order]
    new_faces = rank[inverse.reshape(-1)][np.asarray(faces, dtype=np.int64)]
    return v[keep], new_faces, [np.asarray(a)[keep] for a in attributes]


def _uv(visual, n_vertices: int) -> np.ndarray | None:
    uv = getattr(visual, "uv", None) if getattr(visual, "kind", None) == "texture" else None
    return None if uv is None or len(uv) != n_vertices else np.asarray(uv)


def _has_vertex_normals(path: Path) -> bool:
    """Whether a mesh file gives vertex normals (then its vertices are split as it means
    them): an OBJ with ``vn`` lines, a PLY with an ``nx`` property, an ``NOFF`` file, a glTF
    (whose meshes carry NORMAL as a rule)."""
    suffix = path.suffix.lower()
    if suffix in (".glb", ".gltf"):
        return True
    if suffix == ".stl":
        return False
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 16) if suffix != ".obj" else fh.read()
    except OSError:
        return False
    if suffix == ".obj":
        return re.search(rb"^vn\s", head, re.MULTILINE) is not None
    if suffix == ".ply":
        text = head.split(b"end_header", 1)[0]
        return re.search(rb"^property\s+\w+\s+nx\s*$", text, re.MULTILINE) is not None
    return head.lstrip().startswith(b"NOFF")


def _declared_counts(path: Path) -> dict:
    """{"vertices": n, "faces": m} as a PLY or OFF header declares them (else {})."""
    suffix = path.suffix.lower()
    if suffix not in (".ply", ".off"):
        return {}
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 16)
    except OSError:
        return {}
    counts = {}
    if suffix == ".ply":
        text = head.split(b"end_header", 1)[0]
        for element, key in ((b"vertex", "vertices"), (b"face", "faces")):
            m = re.search(rb"^element\s+" + element + rb"\s+(\d+)", text, re.MULTILINE)
            if m:
                counts[key] = int(m.group(1))
        return counts
    tokens = b" ".join(ln.split(b"#", 1)[0] for ln in head.splitlines()).split()
    if len(tokens) >= 3 and tokens[0].endswith(b"OFF") and tokens[1].isdigit() and tokens[2].isdigit():
        counts = {"vertices": int(tokens[1]), "faces": int(tokens[2])}
    return counts


# -- framing --------------------------------------------------------------------------------------


class Framing(NamedTuple):
    """The default view of a mesh: a `Camera` and the lights that go with it."""

    camera: Camera
    lights: tuple


def framing_sphere(mesh: Mesh | Scene) -> tuple[np.ndarray, float]:
    """(centre, radius) of the box around the vertices that faces use (a stray unused vertex
    does not shrink the object), of a mesh or of all of a scene's objects in world space, the
    radius at least a relative 1e-9 of the centre's distance from the origin (a mesh of any
    scale frames alike)."""
    parts = [(o.mesh, o.transform) for o in mesh.objects] if isinstance(mesh, Scene) else [(mesh, None)]
    boxes = []
    for part, transform in parts:
        used = np.zeros(len(part.vertices), bool)
        used[part.faces.ravel()] = True
        points = part.vertices[used]
        if transform is not None:
            points = points @ transform[:3, :3].T + transform[:3, 3]
        boxes.append((points.min(0), points.max(0)))
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo) / 2)
    floor = 1e-9 * float(np.abs(centre).max())
    if radius <= floor:
        radius = floor if floor > 0 else 1.0  # a single point: any size frames it
    return centre, radius


def default_camera(mesh: Mesh | Scene, width: int = 512, height: int = 512, fov_y: float = 35.0) -> Camera:
    """A camera that frames the bounding sphere (`framing_sphere`) of a mesh, or of a scene's
    objects, from the front (+z),
    a little above, for a `width` x `height` image: the sphere fits the narrower side."""
    centre, radius = framing_sphere(mesh)
    half = math.radians(
        min(fov_y, math.degrees(2 * math.atan(math.tan(math.radians(fov_y) / 2) * width / height))) / 2
    )
    distance = radius / math.sin(half) * 1.05
    direction = np.array([0.35, 0.45, 1.0])
    direction /= np.linalg.norm(direction)
    return Camera(centre + direction * distance, centre, (0, 1, 0), fov_y=fov_y, width=width, height=height)


def point_light_rig(mesh: Mesh | Scene) -> tuple:
    """World point lights around a mesh's or a scene's bounding sphere: a key light above
    right, a dimmer fill from the left, a rim light behind (for the tweak page, whose sliders
    move point lights). Scenes without lights, mesh files and scene files without [[lights]]
    get the camera-fixed `glphong.scene.default_lights` instead."""
    centre, radius = framing_sphere(mesh)
    return (
        PointLight(centre + radius * np.array([2.5, 3.0, 3.5]), (0.85, 0.85, 0.8)),
        PointLight(centre + radius * np.array([-3.5, 1.0, 2.0]), (0.3, 0.32, 0.4)),
        PointLight(centre + radius * np.array([0.0, 2.0, -4.0]), (0.25, 0.25, 0.25)),
    )


def framed_scene(
    mesh,
    width: int = 512,
    height: int = 512,
    *,
    lights=None,
    material: Material | None = None,
    fov_y: float = 35.0,
) -> Scene:
    """`mesh` (a `Mesh`, a sequence of `Object`s, or a ``trimesh.Trimesh`` or
    ``trimesh.Scene``) with `default_camera` framing all of it (vertical field of view
    `fov_y` degrees), `lights` (default: the camera-fixed rig `glphong.scene.default_lights`)
    and `material` (default `Material()`; a bare Mesh's)."""
    if _is_trimesh_scene(mesh):
        mesh = from_trimesh_scene(mesh)
    elif not isinstance(mesh, (Mesh, Object, list, tuple)):
        mesh = as_mesh(mesh)
    probe = Scene(mesh, _PROBE_CAMERA, (), material)
    return Scene(
        probe.objects,
        default_camera(probe, width, height, fov_y),
        camera_lights() if lights is None else lights,
        probe.material,
        ambient=(0.2, 0.2, 0.2),
        background=(0.0, 0.0, 0.0),
    )


#: Stands in for the camera while the bounds of a scene to be framed are taken.
_PROBE_CAMERA = Camera((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


def frame(mesh_or_scene, width: int = 512, height: int = 512, *, fov_y: float = 35.0) -> Framing:
    """The default framing that mesh files get, for a mesh made in code: (camera, the
    camera-fixed light rig `glphong.scene.default_lights`),
    the camera for a `width` x `height` image with vertical field of view `fov_y` degrees.
    Takes a `Mesh`, a ``trimesh.Trimesh``, a ``trimesh.Scene`` (all its nodes) or a `Scene`
    (its mesh); use as ``Scene(mesh, *glphong.frame(mesh, 640, 480))``."""
    if isinstance(mesh_or_scene, Scene):
        target: Mesh | Scene = mesh_or_scene
    elif _is_trimesh_scene(mesh_or_scene):
        target = Scene(from_trimesh_scene(mesh_or_scene), _PROBE_CAMERA, ())
    else:
        target = as_mesh(mesh_or_scene)
    return Framing(default_camera(target, width, height, fov_y), camera_lights())


COURSE_KEYS = (
    "verts",
    "vertex_colors",
    "face_indices",
    "cam_eye",
    "cam_up",
    "cam_lookat",
    "ka",
    "kd",
    "ks",
    "n",
    "light_positions",
    "light_intensities",
    "Ia",
    "M",
    "N",
    "W",
    "H",
    "bg_color",
    "focal",
)


def read_course_dict(path: PathLike) -> dict:
    """The dict saved in a course ``.npy`` file, with every key of docs/conventions.md section 7 present.
    The file is read without running anything stored in it (`glphong.readers.course`): it may hold
    only arrays, numbers, strings, lists and dicts."""
    path = Path(path)
    if not path.is_file():
        raise SceneFileNotFoundError(f"{path}: no such file")
    data = read_npy(path)  # runs nothing stored in the file
    if not isinstance(data, dict):
        raise SceneFileError(
            f"{path}: expected a course scene (a dict saved with np.save), got {type(data).__name__}"
        )
    missing = [k for k in COURSE_KEYS if k not in data]
    if missing:
        raise SceneFileError(f"{path}: missing key(s) {', '.join(missing)} of a course scene")
    return data


#: The scene model's argument names and the course file's keys (docs/conventions.md section 7) they come
#: from, so that errors name the file's keys (ka, kd, ks and the course's own checks do already).
COURSE_NAMES = {
    "vertices": "verts",
    "faces": "face_indices",
    "colors": "vertex_colors",
    "eye": "cam_eye",
    "target": "cam_lookat",
    "up": "cam_up",
    "width": "N",
    "height": "M",
    "sensor_width": "W",
    "sensor_height": "H",
    "fov_y": "focal, H",
    "fov_x": "focal, W",
    "shininess": "n",
    "light position": "light_positions",
    "light intensity": "light_intensities",
    "ambient": "Ia",
    "background": "bg_color",
}


def course_scene(data: dict) -> Scene:
    """A main-API `Scene` from a course scene dict (docs/conventions.md section 7): verts 3 x Nv,
    faces 3 x Nt, lights one a row, pinhole camera from focal, W, H over an N x M image; uint8
    vertex_colors are read as 0..255, and None means the material's grey (as
    `glphong.course.render_object`'s vert_colors=None). Errors name the dict's keys."""
    with _v.renamed(COURSE_NAMES):
        return _course_scene(data)


def _course_scene(data: dict) -> Scene:
    def numbers(key, shape):
        return _v.numeric(key, data[key], f"numbers of shape {shape}")

    def rows(key, shape, columns=None):
        arr = numbers(key, shape)
        if arr.ndim != 2 or arr.shape[0] != 3 or (columns is not None and arr.shape[1] != columns):
            raise InvalidValueError(f"{key}: expected shape {shape}, got shape {arr.shape}")
        return arr

    verts = rows("verts", "(3, Nv)").T
    faces = rows("face_indices", "(3, Nt)").T
    colors = (
        None
        if data["vertex_colors"] is None
        else rows("vertex_colors", f"(3, {len(verts)}) like verts", len(verts)).T
    )
    positions = np.atleast_2d(numbers("light_positions", "(L, 3)").astype(float))
    intensities = np.atleast_2d(numbers("light_intensities", "(L, 3)").astype(float))
    if positions.shape[-1] != 3 or intensities.shape != positions.shape:
        raise InvalidValueError(
            f"light_positions, light_intensities: expected two arrays of shape "
            f"(L, 3), got {positions.shape} and {intensities.shape}"
        )
    mesh = Mesh(verts, faces, colors=colors)
    camera = Camera.pinhole(
        _flat3("cam_eye", data),
        _flat3("cam_lookat", data),
        _flat3("cam_up", data),
        _scalar("focal", data),
        _scalar("W", data),
        _scalar("H", data),
        width=_int("N", data),
        height=_int("M", data),
    )
    lights = tuple(PointLight(p, i) for p, i in zip(positions, intensities))
    material = Material(
        ka=_scalar("ka", data), kd=_scalar("kd", data), ks=_scalar("ks", data), shininess=_scalar("n", data)
    )
    return Scene(
        mesh, camera, lights, material, ambient=_flat3("Ia", data), background=_flat3("bg_color", data)
    )


def course_dict(scene: Scene, focal: float = 70.0) -> dict:
    """`scene` as a course scene dict (docs/conventions.md section 7), the inverse of `course_scene`: verts,
    vertex_colors (the scene's surface colours) 3 x Nv, face_indices 3 x Nt, lights one a
    row, and a pinhole of focal length `focal` (the course's 70 by default) whose W x H sensor
    gives the camera's fields of view over its N x M image. The layout has no place for the
    camera's clip distances, given vertex normals or the material's colour (where the mesh has
    no colours, that colour is in vertex_colors)."""
    focal = _v.real("focal", focal, low=0, low_open=True)
    cam, mat, mesh = scene.camera, scene.material, scene.mesh
    for i, light in enumerate(scene.world_lights()):
        if not isinstance(light, PointLight) or not np.array_equal(light.attenuation, [1.0, 0.0, 0.0]):
            raise InvalidValueError(
                f"lights[{i}]: the course layout holds point lights without "
                f"attenuation, got {scene.lights[i]!r}"
            )
    scene = replace(scene, lights=scene.world_lights())  # camera-fixed lights placed for this camera
    points = [light for light in scene.lights if isinstance(light, PointLight)]  # all, checked above
    sensor_h = 2 * focal * math.tan(math.radians(cam.fov_y) / 2)
    sensor_w = (
        sensor_h * cam.aspect if cam.fov_x is None else 2 * focal * math.tan(math.radians(cam.fov_x) / 2)
    )
    return {
        "verts": mesh.vertices.T.copy(),
        "vertex_colors": np.array(scene.surface_colors()).T,
        "face_indices": mesh.faces.T.copy(),
        "cam_eye": np.array(cam.eye),
        "cam_up": np.array(cam.up),
        "cam_lookat": np.array(cam.target),
        "ka": mat.ka,
        "kd": mat.kd,
        "ks": mat.ks,
        "n": mat.shininess,
        "light_positions": np.array([light.position for light in points]).reshape(-1, 3),
        "light_intensities": np.array([light.intensity for light in points]).reshape(-1, 3),
        "Ia": np.array(scene.ambient),
        "M": cam.height,
        "N": cam.width,
        "W": sensor_w,
        "H": sensor_h,
        "bg_color": np.array(scene.background),
        "focal": focal,
    }


def load_course_scene(path: PathLike) -> Scene:
    """`course_scene` of a course ``.npy`` file; errors name the file and the key."""
    data = read_course_dict(path)
    try:
        return course_scene(data)
    except GlphongError as exc:
        raise SceneFileError(f"{path}: {exc}") from None


def _flat3(key: str, data: dict) -> np.ndarray:
    arr = np.asarray(data[key])
    if arr.size != 3:
        raise InvalidValueError(f"{key}: expected 3 numbers, got shape {arr.shape}")
    return arr.reshape(3)


def _scalar(key: str, data: dict) -> float:
    arr = np.asarray(data[key])
    if arr.size != 1:
        raise InvalidValueError(f"{key}: expected one number, got shape {arr.shape}")
    return _v.real(key, arr.reshape(()).item())


def _int(key: str, data: dict) -> int:
    value = _scalar(key, data)
    if value != int(value):
        raise InvalidValueError(f"{key}: expected a whole number of pixels, got {value:g}")
    return int(value)
