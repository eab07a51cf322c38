"""Files of the channels beyond colour (docs/conventions.md section 11): RGBA PNGs, depth maps,
normal maps and object-id maps, their readers, and pictures of them for people to look at.

Formats (README "Outputs beyond colour"):
- RGBA PNG: 8 bits a channel, straight (not premultiplied) alpha.
- depth: ``.npy`` float32 as rendered (inf where nothing is drawn); ``.png`` 16-bit greyscale
  holding ``round(depth * scale)``, 0 where nothing is drawn, the scale (counts per world unit)
  in the text chunk ``glphong:depth_scale``; ``.exr`` a float32 channel ``Z`` (with OpenEXR).
- normals: ``.png`` 8-bit RGB of ``(n + 1) / 2``, (0, 0, 0) where nothing is drawn (no unit
  normal maps there); ``.npy`` float32 as rendered.
- object ids: ``.png`` holding ``id + 1`` (0 where nothing is drawn): an indexed (palette) PNG
  while every value fits in 8 bits, else 16-bit greyscale; ``.npy`` int32 as rendered.
"""

from __future__ import annotations

import io as _io
import math
import os
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Union

import numpy as np

from . import validate as _v
from .errors import (
    GlphongError,
    InvalidTypeError,
    InvalidValueError,
    SceneFileError,
    SceneFileNotFoundError,
    describe,
)
from .images import rgba_pixels, save_rgba, to_uint8  # noqa: F401  (re-exported)
from .output_files import write_file  # noqa: F401  (re-exported)

PathLike = Union[str, os.PathLike]

#: The text chunk of a 16-bit depth PNG that holds its scale, in counts per world unit.
DEPTH_SCALE_KEY = "glphong:depth_scale"
#: The text chunk of an id PNG that says what its values mean.
IDS_KEY = "glphong:object_id"
IDS_MEANING = "object id + 1; 0 = nothing drawn"
#: Where a 16-bit PNG saturates.
MAX_16 = 65535
#: Each 0 of a depth PNG is "nothing drawn": a covered pixel holds at least this.
MIN_COVERED = 1

DEPTH_SUFFIXES = (".npy", ".png", ".exr")
NORMAL_SUFFIXES = (".npy", ".png")
ID_SUFFIXES = (".npy", ".png")

#: viridis (van der Walt and Smith, CC0), 17 evenly spaced samples from dark to light; its
#: lightness rises monotonically, so `colorize` reads near (light) to far (dark) in grey too.
VIRIDIS = np.array(
    [
        (0.2670, 0.0049, 0.3294),
        (0.2823, 0.0950, 0.4173),
        (0.2788, 0.1755, 0.4834),
        (0.2590, 0.2515, 0.5247),
        (0.2297, 0.3224, 0.5457),
        (0.1994, 0.3876, 0.5546),
        (0.1727, 0.4488, 0.5579),
        (0.1490, 0.5081, 0.5573),
        (0.1276, 0.5669, 0.5506),
        (0.1206, 0.6258, 0.5335),
        (0.1579, 0.6838, 0.5017),
        (0.2461, 0.7389, 0.4520),
        (0.3692, 0.7889, 0.3829),
        (0.5160, 0.8312, 0.2943),
        (0.6785, 0.8637, 0.1895),
        (0.8456, 0.8873, 0.0997),
        (0.9932, 0.9062, 0.1439),
    ]
)
#: The colour `colorize` gives pixels where nothing is drawn: a neutral grey off the ramp.
UNCOVERED_GREY = (0.82, 0.82, 0.82)


# -- checking arguments -----------------------------------------------------------------------------


def check_suffix(path: PathLike, suffixes: Sequence[str], name: str = "path") -> str:
    """`path`'s suffix (lower case), which must be one of `suffixes`; errors name `name`."""
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidTypeError(f"{name}: expected a file path, got {describe(path)}")
    suffix = Path(os.fspath(path)).suffix.lower()
    if suffix not in suffixes:
        raise InvalidValueError(
            f"{name}: expected a file name ending in {', '.join(suffixes)}, got {os.fspath(path)!r}"
        )
    return suffix


def _map(name: str, value, channels: int, what: str) -> np.ndarray:
    """`value` as an array of shape (H, W) (`channels` 0) or (H, W, channels), non-empty, of
    numbers (not yet converted)."""
    shape = "(H, W)" if channels == 0 else f"(H, W, {channels})"
    if isinstance(value, (str, bytes)) or value is None:
        raise InvalidTypeError(f"{name}: expected {what} of shape {shape}, got {describe(value)}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidValueError(
            f"{name}: expected {what} of shape {shape}, got something NumPy cannot read as one ({exc})"
        ) from None
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise InvalidTypeError(f"{name}: expected {what} of shape {shape}, got {describe(arr)}")
    ndim = 2 if channels == 0 else 3
    if arr.ndim != ndim or (channels and arr.shape[2] != channels):
        raise InvalidValueError(f"{name}: expected {what} of shape {shape}, got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidValueError(f"{name}: expected a non-empty map, got shape {arr.shape}")
    return arr


def _depth(depth) -> np.ndarray:
    """A depth map checked: (H, W) real, each value >= 0 or +inf (nothing drawn); float32."""
    arr = _map("depth", depth, 0, "a depth map (floats, world units)").astype(np.float32)
    bad = np.isnan(arr) | (arr < 0)
    if bad.any():
        raise InvalidValueError(
            f"depth: expected distances >= 0 (inf where nothing is drawn), got "
            f"{int(bad.sum())} NaN or negative value(s)"
        )
    return arr


def _normals(normal) -> np.ndarray:
    """A normal map checked: (H, W, 3) finite, components in [-1, 1] (a little slack); float32."""
    arr = _map("normal", normal, 3, "a normal map (floats)").astype(np.float32)
    if not np.all(np.isfinite(arr)):
        raise InvalidValueError(
            "normal: expected finite numbers (0 where nothing is drawn), got "
            f"{int(np.count_nonzero(~np.isfinite(arr)))} NaN or infinite value(s)"
        )
    if np.abs(arr).max() > 1.001:
        raise InvalidValueError(
            f"normal: expected unit normals (components in [-1, 1]), got "
            f"components up to {np.abs(arr).max():g}"
        )
    return arr


def _ids(ids) -> np.ndarray:
    """An id map checked: (H, W) integers >= -1; int64."""
    arr = _map("ids", ids, 0, "an object-id map (integers, -1 where nothing)")
    if not np.issubdtype(arr.dtype, np.integer):
        raise InvalidTypeError(f"ids: expected integers (-1 where nothing is drawn), got dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    if arr.min() < -1:
        raise InvalidValueError(f"ids: expected ids >= 0, or -1 where nothing is drawn, got {int(arr.min())}")
    return arr


# -- writing --------------------------------------------------------------------------------------


def _write(path: PathLike, data: bytes | Callable, what: str) -> Path:
    return write_file(path, data, what=what)


def _png(
    image, mode: str, *, palette: np.ndarray | None = None, text: Mapping[str, str] | None = None
) -> bytes:
    """The bytes of a PNG of `image` (uint8 or uint16 array) in Pillow `mode`."""
    from PIL import Image
    from PIL.PngImagePlugin import PngInfo

    image = np.ascontiguousarray(image)
    if mode == "P":
        picture = Image.frombytes("P", (image.shape[1], image.shape[0]), image.tobytes())
    else:
        picture = Image.fromarray(image)  # uint8 (H, W, 3 | 4) -> RGB | RGBA, uint16 (H, W) -> I;16
        assert picture.mode == mode, (picture.mode, mode)
    if palette is not None:
        picture.putpalette(np.asarray(palette, np.uint8).tobytes())
    info = PngInfo()
    for key, value in (text or {}).items():
        info.add_text(key, value)
    buf = _io.BytesIO()
    picture.save(buf, format="PNG", pnginfo=info)
    return buf.getvalue()


def _npy(arr: np.ndarray) -> bytes:
    buf = _io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def depth_scale(depth, scale: float | None = None) -> float:
    """The scale (counts per world unit) of a 16-bit depth PNG of `depth`: `scale` if given
    (checked to fit), else the largest power of ten at which the farthest drawn point fits
    in 16 bits (1000 for a far point between 6.6 and 65.5 units)."""

    arr = _depth(depth)
    finite = arr[np.isfinite(arr)]
    far = float(finite.max()) if finite.size else 0.0
    if scale is not None:
        scale = _v.real("scale", scale, low=0, low_open=True)
        if round(far * scale) > MAX_16:
            raise InvalidValueError(
                f"scale: the farthest drawn point, {far:g} units, needs a scale "
                f"of at most {MAX_16 / far:g} counts per unit for a 16-bit PNG, got "
                f"{scale:g} (or save the depth as .npy or .exr)"
            )
        return scale
    if far <= 0:
        return 1000.0
    k = math.floor(math.log10(MAX_16 / far))
    while round(far * 10.0**k) > MAX_16:  # log10 rounding at the edge
        k -= 1
    return 10.0**k


def save_depth(depth, path: PathLike, *, scale: float | None = None) -> Path:
    """Write a depth map ((H, W) floats: distance along the viewing axis in world units, inf
    where nothing is drawn, docs/conventions.md section 11) at `path`, by suffix:

    - ``.npy``: float32 as is;
    - ``.png``: 16-bit greyscale of ``round(depth * scale)`` (at least 1), 0 where nothing is
      drawn; `scale` in counts per world unit (default: `depth_scale`), stored in the text chunk
      ``glphong:depth_scale``. Read it back with `load_depth` (depth = value / scale);
    - ``.exr``: one float32 channel ``Z`` as is (needs the OpenEXR package: glphong[exr]).
    """
    suffix = check_suffix(path, DEPTH_SUFFIXES)
    return _write(path, encode_depth(depth, suffix, scale=scale), "depth map")


def encode_depth(depth, suffix: str = ".png", *, scale: float | None = None) -> bytes:
    """The bytes of the file `save_depth` writes for a path ending in `suffix` (".npy",
    ".png" or ".exr")."""
    suffix = check_suffix(f"depth{suffix}", DEPTH_SUFFIXES, "suffix")
    arr = _depth(depth)
    if suffix == ".npy":
        return _npy(arr)
    if suffix == ".exr":
        return _exr(arr)
    s = depth_scale(arr, scale)
    covered = np.isfinite(arr)
    counts = np.zeros(arr.shape, np.uint16)
    counts[covered] = np.clip(np.rint(arr[covered].astype(np.float64) * s), MIN_COVERED, MAX_16)
    return _png(
        counts,
        "I;16",
        text={
            DEPTH_SCALE_KEY: repr(s),
            "Description": f"depth = value / {s!r} world units along the viewing axis; 0 = nothing drawn",
        },
    )


def save_normals(normal, path: PathLike) -> Path:
    """Write a normal map ((H, W, 3) unit world normals, 0 where nothing is drawn) at `path`:
    ``.png`` 8-bit RGB of ``round(255 * (n + 1) / 2)``, (0, 0, 0) where the normal is 0;
    ``.npy`` float32 as is. `load_normals` reads either back."""
    suffix = check_suffix(path, NORMAL_SUFFIXES)
    return _write(path, encode_normals(normal, suffix), "normal map")


def encode_normals(normal, suffix: str = ".png") -> bytes:
    """The bytes of the file `save_normals` writes for a path ending in `suffix`."""
    suffix = check_suffix(f"normals{suffix}", NORMAL_SUFFIXES, "suffix")
    if suffix == ".npy":
        return _npy(_normals(normal))
    return _png(normal_pixels(normal), "RGB")


def normal_pixels(normal) -> np.ndarray:
    """(H, W, 3) uint8: the pixels of a normal map's PNG, ``round(255 * (n + 1) / 2)``, (0, 0, 0)
    where the normal is 0."""
    arr = _normals(normal)
    pixels = np.rint((np.clip(arr, -1, 1).astype(np.float64) + 1.0) * 127.5).astype(np.uint8)
    pixels[~arr.any(axis=2)] = 0
    return pixels


def save_ids(ids, path: PathLike) -> Path:
    """Write an object-id map ((H, W) integers: index into scene.objects, -1 where nothing is
    drawn) at `path`: ``.png`` holding ``id + 1`` (0 = nothing drawn), an indexed PNG whose
    palette is `id_colors` (black where nothing) while every id is below 255, else 16-bit
    greyscale (ids up to 65534); ``.npy`` int32 as is. `load_ids` reads either back."""
    suffix = check_suffix(path, ID_SUFFIXES)
    return _write(path, encode_ids(ids, suffix), "id map")


def encode_ids(ids, suffix: str = ".png") -> bytes:
    """The bytes of the file `save_ids` writes for a path ending in `suffix`."""
    suffix = check_suffix(f"ids{suffix}", ID_SUFFIXES, "suffix")
    arr = _ids(ids)
    if suffix == ".npy":
        if arr.max() > np.iinfo(np.int32).max:
            raise InvalidValueError(f"ids: expected ids that fit int32, got {int(arr.max())}")
        return _npy(arr.astype(np.int32))
    values = arr + 1
    top = int(values.max())
    if top > MAX_16:
        raise InvalidValueError(
            f"ids: a 16-bit PNG holds ids up to {MAX_16 - 1}, got {top - 1} (save them as .npy)"
        )
    text = {IDS_KEY: IDS_MEANING}
    if top <= 255:
        palette = np.concatenate([np.zeros((1, 3), np.uint8), id_colors(255)])
        data = _png(values.astype(np.uint8), "P", palette=palette, text=text)
    else:
        data = _png(values.astype(np.uint16), "I;16", text=text)
    return data


def _exr(depth: np.ndarray) -> bytes:
    OpenEXR = _openexr()
    buf = _io.BytesIO()
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "comment": "Z: distance along the viewing axis in world units; inf = nothing drawn",
    }
    OpenEXR.File(header, {"Z": np.ascontiguousarray(depth, np.float32)}).write(buf)
    return buf.getvalue()


def _openexr():
    try:
        import OpenEXR
    except ImportError:
        raise GlphongError(
            "path: a .exr depth map needs the OpenEXR package (pip install "
            "'glphong[exr]'); save .npy or .png instead"
        ) from None
    return OpenEXR


# -- reading --------------------------------------------------------------------------------------


def _read_png(path: PathLike, what: str):
    """(pixels, Pillow mode, text chunks) of the PNG at `path`."""
    from PIL import Image

    p = Path(os.fspath(path))
    if not p.is_file():
        raise SceneFileNotFoundError(f"{p}: no such file")
    try:
        with Image.open(p) as picture:
            picture.load()
            return np.asarray(picture), picture.mode, dict(getattr(picture, "text", {}))
    except (OSError, ValueError) as exc:
        raise SceneFileError(f"{p}: not a readable {what} PNG ({exc})") from None


def _read_npy(path: PathLike, what: str) -> np.ndarray:
    p = Path(os.fspath(path))
    if not p.is_file():
        raise SceneFileNotFoundError(f"{p}: no such file")
    try:
        return np.load(p, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise SceneFileError(f"{p}: not a readable {what} .npy file ({exc})") from None


def _checked(path: PathLike, check: Callable[[np.ndarray], np.ndarray], arr: np.ndarray) -> np.ndarray:
    """`check(arr)`, its error naming the file."""
    try:
        return check(arr)
    except GlphongError as exc:
        raise SceneFileError(f"{os.fspath(path)}: {exc}") from None


def load_depth(path: PathLike, *, scale: float | None = None) -> np.ndarray:
    """The depth map `save_depth` wrote at `path`: (H, W) float32 world units, inf where
    nothing is drawn. A PNG without glphong's scale chunk needs `scale` (counts per unit);
    a given `scale` overrides the chunk."""

    suffix = check_suffix(path, DEPTH_SUFFIXES)
    if suffix == ".npy":
        return _checked(path, _depth, _read_npy(path, "depth"))
    if suffix == ".exr":
        OpenEXR = _openexr()
        try:
            with OpenEXR.File(os.fspath(path)) as f:
                channels = f.channels()
                if "Z" not in channels:
                    raise GlphongError(f"has no Z channel (channels: {', '.join(channels)})")
                z = np.array(channels["Z"].pixels)
        except GlphongError:
            raise
        except Exception as exc:  # OpenEXR raises RuntimeError and others for a bad file
            raise SceneFileError(f"{os.fspath(path)}: not a readable depth .exr ({exc})") from None
        return _checked(path, _depth, z)
    pixels, mode, text = _read_png(path, "depth")
    if pixels.ndim != 2 or mode not in ("I;16", "I;16B", "I", "L"):
        raise SceneFileError(f"{os.fspath(path)}: expected a greyscale depth PNG, got mode {mode}")
    if scale is None:
        if DEPTH_SCALE_KEY not in text:
            raise InvalidValueError(
                f"scale: {os.fspath(path)} has no {DEPTH_SCALE_KEY} chunk; give "
                f"scale= (counts per world unit), got None"
            )
        try:
            scale = float(text[DEPTH_SCALE_KEY])
        except ValueError:
            raise SceneFileError(
                f"{os.fspath(path)}: {DEPTH_SCALE_KEY} is not a number: {text[DEPTH_SCALE_KEY]!r}"
            ) from None
    scale = _v.real("scale", scale, low=0, low_open=True)
    counts = pixels.astype(np.float64)
    return np.where(counts > 0, counts / scale, np.inf).astype(np.float32)


def load_normals(path: PathLike) -> np.ndarray:
    """The normal map `save_normals` wrote at `path`: (H, W, 3) float32 unit normals
    (renormalised after the PNG's 8-bit rounding, within about 0.006), 0 where nothing."""
    suffix = check_suffix(path, NORMAL_SUFFIXES)
    if suffix == ".npy":
        return _checked(path, _normals, _read_npy(path, "normal"))
    pixels, mode, _ = _read_png(path, "normal")
    if mode != "RGB":
        raise SceneFileError(f"{os.fspath(path)}: expected an RGB normal PNG, got mode {mode}")
    n = pixels.astype(np.float64) / 127.5 - 1.0
    length = np.linalg.norm(n, axis=2, keepdims=True)
    drawn = pixels.any(axis=2)
    out = np.zeros(n.shape, np.float32)
    out[drawn] = (n / np.maximum(length, 1e-12))[drawn]
    return out


def load_ids(path: PathLike) -> np.ndarray:
    """The object-id map `save_ids` wrote at `path`: (H, W) int32, -1 where nothing."""
    suffix = check_suffix(path, ID_SUFFIXES)
    if suffix == ".npy":
        return _checked(path, _ids, _read_npy(path, "id")).astype(np.int32)
    pixels, mode, _ = _read_png(path, "id")
    if pixels.ndim != 2 or mode not in ("P", "L", "I;16", "I;16B", "I"):
        raise SceneFileError(f"{os.fspath(path)}: expected an indexed or greyscale id PNG, got mode {mode}")
    return pixels.astype(np.int32) - 1


# -- pictures -------------------------------------------------------------------------------------


def id_colors(count: int) -> np.ndarray:
    """(count, 3) uint8: the colour of each object id 0, 1, ... in id maps. Hues step by the
    golden ratio of a turn (137.5 degrees the short way), so neighbouring ids are far apart
    in hue, and the value cycles through three levels, so ids of close hue (5 or 8 apart)
    still differ in lightness."""
    k = np.arange(count, dtype=np.float64)
    hue = (k * 0.6180339887498949) % 1.0
    sat = np.full(count, 0.75)
    val = np.array([0.95, 0.75, 0.55])[np.arange(count) % 3]
    return np.rint(_hsv_to_rgb(hue, sat, val) * 255).astype(np.uint8)


def _hsv_to_rgb(h: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    i = np.floor(h * 6).astype(int) % 6
    f = h * 6 - np.floor(h * 6)
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    table = np.stack(
        [np.stack(c, -1) for c in ((v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q))]
    )
    return table[i, np.arange(len(h))]


def colorize_ids(ids) -> np.ndarray:
    """A picture of an object-id map: (H, W, 3) float32, each id in its `id_colors` colour,
    black where nothing is drawn (what an id PNG shows)."""
    arr = _ids(ids)
    colors = np.concatenate([np.zeros((1, 3), np.uint8), id_colors(int(arr.max()) + 1)])
    return (colors[arr + 1] / 255.0).astype(np.float32)


def colorize(
    depth,
    *,
    near: float | None = None,
    far: float | None = None,
    background: tuple[float, float, float] = UNCOVERED_GREY,
) -> np.ndarray:
    """A picture of a depth map ((H, W), inf where nothing is drawn): (H, W, 3) float32 in
    [0, 1], viridis from light yellow at `near` to dark blue-purple at `far` (defaults: the
    nearest and farthest drawn points; depths beyond are clamped), `background` where nothing
    is drawn."""

    arr = _depth(depth).astype(np.float64)
    covered = np.isfinite(arr)
    drawn = arr[covered]
    lo = float(drawn.min()) if near is None and drawn.size else near
    hi = float(drawn.max()) if far is None and drawn.size else far
    lo = 0.0 if lo is None else _v.real("near", lo)
    hi = 1.0 if hi is None else _v.real("far", hi)
    if hi < lo:
        raise InvalidValueError(f"far: expected at least near ({lo:g}), got {hi:g}")
    out = np.empty(arr.shape + (3,), np.float64)
    out[:] = _v.vec3("background", background, unit_range=True)
    t = np.ones(drawn.shape) if hi == lo else np.clip((hi - drawn) / (hi - lo), 0.0, 1.0)
    x = t * (len(VIRIDIS) - 1)
    i = np.minimum(x.astype(int), len(VIRIDIS) - 2)
    f = (x - i)[:, None]
    out[covered] = VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f
    return out.astype(np.float32)


# -- frames ---------------------------------------------------------------------------------------


def save_frame(
    frame: Mapping[str, np.ndarray],
    path: PathLike | None = None,
    *,
    depth: PathLike | None = None,
    normals: PathLike | None = None,
    ids: PathLike | None = None,
    premultiplied: bool = False,
) -> tuple[Path, ...]:
    """Write the channels of `frame` (a `glphong.Frame` or a mapping of channel arrays) to
    the files given: `path` the colour PNG (RGBA where the frame has alpha; `premultiplied`
    as in `rgba_pixels`), `depth`, `normals`, `ids` as `save_depth`, `save_normals`, `save_ids`
    write them. Every name, channel and folder is checked before the first file is written.
    Returns the paths written."""
    jobs = []
    if path is not None:
        from .images import save_png

        _need(frame, "color", "path")
        jobs.append(
            partial(save_png, frame["color"], path, alpha=frame.get("alpha"), premultiplied=premultiplied)
        )
    for target, channel, suffixes, writer, arg in (
        (depth, "depth", DEPTH_SUFFIXES, save_depth, "depth"),
        (normals, "normal", NORMAL_SUFFIXES, save_normals, "normals"),
        (ids, "object_id", ID_SUFFIXES, save_ids, "ids"),
    ):
        if target is not None:
            _need(frame, channel, arg)
            if check_suffix(target, suffixes, arg) == ".exr":
                _openexr()
            jobs.append(partial(writer, frame[channel], target))
    from .output_files import check_writable

    for target, arg in ((path, "path"), (depth, "depth"), (normals, "normals"), (ids, "ids")):
        if target is not None:
            check_writable(target, arg)
    return tuple(job() for job in jobs)


def _need(frame: Mapping[str, np.ndarray], channel: str, arg: str) -> None:
    if channel not in frame:
        raise InvalidValueError(
            f"{arg}: the frame has no {channel!r} channel (it has "
            f"{', '.join(frame) or 'none'}); render with outputs=(..., {channel!r})"
        )
