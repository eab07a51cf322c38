"""Image files: colour frames quantised to 8 bits (optionally gamma-encoded), encoded as PNG, JPEG
or WebP by suffix, and written atomically through `glphong.output_files`."""

from __future__ import annotations

import os
from pathlib import Path
from typing import BinaryIO, Callable

import numpy as np

from . import validate as _v
from .errors import (
    InvalidValueError,
    out_of_memory,
)
from .output_files import PathLike, write_file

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
