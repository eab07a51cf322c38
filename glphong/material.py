"""Surfaces in the scene model (docs/conventions.md sections 1 and 10): a `Material` (the Phong
coefficients, a base colour, two-sidedness) and the `Texture` it may carry (texels, wrap mode,
mipmaps, a uv transform: `uv_matrix` builds one)."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from . import validate as _v
from .camera import MAX_IMAGE_SIDE
from .errors import InvalidTypeError, InvalidValueError, describe
from .value_types import Vec3, _frozen, _ValueEquality

WRAP_MODES = ("repeat", "clamp", "mirror")
ALPHA_MODES = ("opaque", "mask", "blend")

#: The uv transform that changes nothing (`Texture.uv_transform`'s default).
IDENTITY_UV = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
IDENTITY_UV.flags.writeable = False


def uv_matrix(offset=(0.0, 0.0), rotation: float = 0.0, scale=(1.0, 1.0)) -> np.ndarray:
    """The 2 x 3 uv transform ``T(offset) @ R(rotation) @ S(scale)`` in glphong's uv (origin
    bottom-left, v up: docs/conventions.md section 10): the uv is scaled by `scale` (a number
    or (su, sv)), turned `rotation` degrees counter-clockwise about (0, 0), then moved by
    `offset` (du, dv). `Texture(..., uv_transform=uv_matrix(...))` samples the texture at the
    transformed uv, so the picture on the surface moves the other way: an offset of (0.5, 0)
    shows the texture's right half where its left half was."""
    du, dv = _v.as_array("uv offset", offset, (2,))
    angle = math.radians(_v.real("uv rotation", rotation))
    if isinstance(scale, numbers.Real) and not isinstance(scale, bool):
        scale = (scale, scale)
    su, sv = _v.as_array("uv scale", scale, (2,))
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c * su, -s * sv, du], [s * su, c * sv, dv]]) + 0.0  # no -0.0


class Texture:
    """An image for a material's colour (docs/conventions.md section 10): (h, w), (h, w, 3) or
    (h, w, 4) texels, row 0 on top as Pillow and imageio return them; uint8 (value / 255) or floats in [0, 1].
    An alpha channel is kept (`has_alpha`): a material's alpha_mode decides what it does
    (docs/conventions.md section 14). wrap: "repeat" (default), "clamp" or
    "mirror" for both directions, or a pair (wrap_s, wrap_t) for u and v. mipmaps: sample from
    a mip pyramid (`pyramid`), trilinearly, where the texture is minified (the default), or
    bilinearly from the image alone (section 14). uv_transform: a 2 x 3 matrix M (rows) that
    takes the mesh's uv to the uv the texture is sampled at, ``uv' = M @ (u, v, 1)``, in
    glphong's uv (section 14; `uv_matrix` builds one from an offset, a rotation and a scale;
    None, the default, is the identity). Compares by identity, like a Mesh, and is uploaded
    once however many materials use it."""

    __slots__ = ("image", "wrap", "mipmaps", "uv_transform", "_pyramid", "__weakref__")

    def __init__(
        self,
        image,
        wrap: str | tuple[str, str] = "repeat",
        mipmaps: bool = True,
        uv_transform=None,
    ):
        arr = _v.numeric("texture", image, "an image array of shape (h, w), (h, w, 3) or (h, w, 4)")
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[:, :, 0]
        if arr.ndim == 2:
            arr = np.repeat(arr[:, :, None], 3, axis=2)
        if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise InvalidValueError(
                f"texture: expected an image of shape (h, w), (h, w, 3) or "
                f"(h, w, 4), got shape {tuple(np.shape(image))}"
            )
        if max(arr.shape[:2]) > MAX_IMAGE_SIDE:
            raise InvalidValueError(
                f"texture: expected sides of at most {MAX_IMAGE_SIDE} texels, "
                f"got {arr.shape[1]}x{arr.shape[0]}"
            )
        if arr.dtype == np.uint8:
            texels = arr
        elif arr.dtype == bool or np.issubdtype(arr.dtype, np.integer):
            raise InvalidTypeError(
                f"texture: expected uint8 texels or floats in [0, 1], got dtype {arr.dtype}"
            )
        else:
            texels = arr.astype(np.float32)
            if not np.all(np.isfinite(texels)) or texels.min() < 0 or texels.max() > 1:
                raise InvalidValueError(
                    f"texture: expected float texels in [0, 1], got values from "
                    f"{np.nanmin(texels):g} to {np.nanmax(texels):g}"
                )
        pair = (wrap, wrap) if isinstance(wrap, str) else tuple(wrap)
        if len(pair) != 2:
            raise InvalidValueError(
                f"texture wrap: expected a mode or a pair (wrap_s, wrap_t) of "
                f"{', '.join(map(repr, WRAP_MODES))}, got {wrap!r}"
            )
        self.image = _frozen(texels)
        self.wrap = tuple(_v.choice("texture wrap", w, WRAP_MODES) for w in pair)
        if not isinstance(mipmaps, (bool, np.bool_)):
            raise InvalidTypeError(f"texture mipmaps: expected True or False, got {describe(mipmaps)}")
        self.mipmaps = bool(mipmaps)
        if uv_transform is None:
            self.uv_transform = IDENTITY_UV
        else:
            self.uv_transform = _frozen(_v.as_array("texture uv_transform", uv_transform, (2, 3)))
        self._pyramid: list[np.ndarray] | None = None

    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    @property
    def height(self) -> int:
        return int(self.image.shape[0])

    @property
    def has_alpha(self) -> bool:
        """Whether the texels carry an alpha channel (an (h, w, 4) image)."""
        return int(self.image.shape[2]) == 4

    @property
    def transformed(self) -> bool:
        """Whether `uv_transform` is other than the identity."""
        return not np.array_equal(self.uv_transform, IDENTITY_UV)

    def transform_uv(self, uv: np.ndarray) -> np.ndarray:
        """(K, 2) the uv the texture is sampled at for the mesh's `uv` (K, 2)."""
        if not self.transformed:
            return uv
        m = self.uv_transform
        return uv @ m[:, :2].T + m[:, 2]

    def texels(self) -> np.ndarray:
        """(h, w, 3) float64 texel colours in [0, 1]."""
        return self.rgba()[:, :, :3]

    def rgba(self) -> np.ndarray:
        """(h, w, 4) float64 texel values in [0, 1], the alpha 1 where the image has none."""
        image = self.image
        if not self.has_alpha:
            opaque = np.full(image.shape[:2] + (1,), 255 if image.dtype == np.uint8 else 1, image.dtype)
            image = np.concatenate([image, opaque], axis=2)
        if image.dtype == np.uint8:
            return image / 255.0
        return image.astype(np.float64)

    def pyramid(self) -> list[np.ndarray]:
        """The mip levels, read-only arrays of the image's dtype: level 0 is the image, each
        next one half its size (rounded down, at least 1) and each texel the mean of a 2 x 2
        box of the level above (the last row or column of an odd size left out; uint8 means
        rounded), down to 1 x 1. Made once, on first use."""
        if self._pyramid is None:
            self._pyramid = mip_pyramid(self.image)
        return self._pyramid

    def __repr__(self) -> str:
        extra = "" if self.mipmaps else ", mipmaps=False"
        if self.transformed:
            extra += f", uv_transform={self.uv_transform.tolist()}"
        return f"Texture({self.width}x{self.height}, {self.image.dtype}, wrap={self.wrap}{extra})"


def mip_pyramid(image: np.ndarray) -> list[np.ndarray]:
    """`Texture.pyramid`'s levels of `image` (h, w, C)."""
    levels = [image]
    while max(levels[-1].shape[:2]) > 1:
        top = levels[-1]
        h, w, c = top.shape
        h2, w2 = max(1, h // 2), max(1, w // 2)
        # The 2 x 2 boxes: an odd size's last row or column left out, a side of 1 used twice.
        top = top[: 2 * h2] if h > 1 else np.concatenate([top, top], axis=0)
        top = top[:, : 2 * w2] if w > 1 else np.concatenate([top, top], axis=1)
        wide: np.ndarray = top.astype(np.uint16 if image.dtype == np.uint8 else np.float64)
        box = wide[0::2, 0::2] + wide[1::2, 0::2] + wide[0::2, 1::2] + wide[1::2, 1::2]
        if image.dtype == np.uint8:
            level = np.rint(box * np.float32(0.25)).astype(np.uint8)
        else:
            level = (box / 4).astype(image.dtype)
        levels.append(_frozen(level))
    return levels


@dataclass(frozen=True, eq=False)
class Material(_ValueEquality):
    """Phong material (docs/conventions.md sections 1, 9, 10): ambient, diffuse and specular coefficients, the
    Phong exponent, the surface colour used where the mesh has no vertex colours, an optional
    `texture` (a `Texture`, or an image array made into one) that multiplies the colour at
    each point through the mesh's uv, and `two_sided`: light the side of a triangle the eye
    sees (the normal flipped towards the eye where the eye is behind the triangle's plane).

    `emissive` (RGB in [0, 1], default black) times `emissive_texture(uv)` where given is light
    the surface gives off itself, added after lighting: ``I = clamp(c * I_lit + E, 0, 1)``
    (docs/conventions.md section 14).

    Alpha: `opacity` in [0, 1] times the texture's alpha is the surface's alpha a.
    `alpha_mode` "opaque" (the default) ignores it; "mask" discards the points where
    a < `alpha_cutoff` (a cut-out: leaves, fences); "blend" draws the surface over what lies
    behind it, ``a C + (1 - a) C_behind``, after every opaque surface, farthest first.

    `normal_texture`: a tangent-space normal map (n = 2 texel - 1, its x and y times
    `normal_scale`) that bends the normal lighting uses, through the mesh's uv and tangents.

    `specular_texture`: a specular map; the specular coefficient at a point is `ks` times the
    mean of the texel's R, G and B (a black texel: no highlight). `shininess_texture`: the
    Phong exponent at a point is `shininess` times the mean t of the texel's R, G and B, so a
    white texel keeps `shininess` and t = 0 gives the exponent 0 (the full `ks` wherever the
    light reaches the front, as `shininess=0` does). Both through the mesh's uv, where it has
    uv (docs/conventions.md section 14)."""

    ka: float = 0.1
    kd: float = 0.8
    ks: float = 0.5
    shininess: float = 32.0
    color: Vec3 = (0.8, 0.8, 0.8)
    texture: Texture | None = None
    two_sided: bool = False
    emissive: Vec3 = (0.0, 0.0, 0.0)
    emissive_texture: Texture | None = None
    opacity: float = 1.0
    alpha_mode: str = "opaque"
    alpha_cutoff: float = 0.5
    normal_texture: Texture | None = None
    normal_scale: float = 1.0
    specular_texture: Texture | None = None
    shininess_texture: Texture | None = None

    def __post_init__(self):
        for name in ("ka", "kd", "ks", "shininess"):
            object.__setattr__(self, name, _v.real(name, getattr(self, name), low=0))
        object.__setattr__(self, "color", _v.vec3("color", self.color, unit_range=True))
        if self.texture is not None and not isinstance(self.texture, Texture):
            object.__setattr__(self, "texture", Texture(self.texture))
        if not isinstance(self.two_sided, (bool, np.bool_)):
            raise InvalidTypeError(f"two_sided: expected True or False, got {describe(self.two_sided)}")
        object.__setattr__(self, "two_sided", bool(self.two_sided))
        object.__setattr__(self, "emissive", _v.vec3("emissive", self.emissive, unit_range=True))
        if self.emissive_texture is not None and not isinstance(self.emissive_texture, Texture):
            object.__setattr__(self, "emissive_texture", Texture(self.emissive_texture))
        object.__setattr__(self, "opacity", _v.real("opacity", self.opacity, low=0, high=1))
        object.__setattr__(self, "alpha_mode", _v.choice("alpha_mode", self.alpha_mode, ALPHA_MODES))
        object.__setattr__(self, "alpha_cutoff", _v.real("alpha_cutoff", self.alpha_cutoff, low=0, high=1))
        if self.normal_texture is not None and not isinstance(self.normal_texture, Texture):
            object.__setattr__(self, "normal_texture", Texture(self.normal_texture))
        object.__setattr__(self, "normal_scale", _v.real("normal_scale", self.normal_scale))
        for name in ("specular_texture", "shininess_texture"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Texture):
                object.__setattr__(self, name, _map(name, value))

    @property
    def emits(self) -> bool:
        """Whether the material adds any emission (a non-black `emissive`)."""
        return bool(np.any(np.asarray(self.emissive) > 0))


def _map(name: str, image) -> Texture:
    """`image` made into a Texture, its errors naming the material's argument `name`."""
    try:
        return Texture(image)
    except (InvalidTypeError, InvalidValueError) as exc:
        raise type(exc)(f"{name}: {str(exc).removeprefix('texture: ')}") from None
