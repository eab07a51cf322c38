"""The tables and values of a TOML scene file, each checked on its own with an error naming the
key, what was expected and what was given: numbers, vectors, the size, the shading, the camera,
materials with their textures, lights; and reading the TOML itself."""

from __future__ import annotations

import numbers
import re
import sys
import warnings
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

from . import validate as _v
from .errors import GlphongError, InvalidTypeError, InvalidValueError, SceneFileError, SceneFileNotFoundError
from .limits import MAX_CPU_PIXELS
from .material import ALPHA_MODES, uv_matrix
from .readers.files import is_regular
from .readers.meshes import MESH_FILE_MATERIAL
from .scene import (
    MAX_IMAGE_SIDE,
    WRAP_MODES,
    Camera,
    DirectionalLight,
    Material,
    PointLight,
    SpotLight,
    Texture,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python < 3.11 only
    import tomli as tomllib


#: The keys each table may hold.
TOP_KEYS = ("mesh", "objects", "shading", "size", "ambient", "background", "camera", "material", "lights")


CAMERA_KEYS = (
    "eye",
    "target",
    "up",
    "fov",
    "focal",
    "sensor_width",
    "sensor_height",
    "near",
    "far",
    "projection",
    "height",
)


MATERIAL_KEYS = (
    "ka",
    "kd",
    "ks",
    "shininess",
    "color",
    "texture",
    "wrap",
    "mipmaps",
    "uv_transform",
    "uv_offset",
    "uv_rotate",
    "uv_scale",
    "two_sided",
    "emissive",
    "emissive_texture",
    "opacity",
    "alpha_mode",
    "alpha_cutoff",
    "normal_texture",
    "normal_scale",
    "specular_texture",
    "shininess_texture",
)


OBJECT_KEYS = ("mesh", "name", "transform", "translate", "rotate", "scale", "material", "casts_shadow")


LIGHT_KEYS = (
    "type",
    "position",
    "direction",
    "intensity",
    "attenuation",
    "space",
    "inner_cone",
    "outer_cone",
    "range",
    "shadow",
)


LIGHT_TYPES = ("point", "directional", "spot")


#: The built-in shading modes (a file may also name a mode of your own, drawn with --shaders DIR).
FILE_SHADINGS = ("phong", "gouraud", "flat")


_MODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")


@contextmanager
def _naming(path: Path):
    """Turn a glphong error raised inside (it names the key) into a `SceneFileError` that
    names the file too."""
    try:
        yield
    except (SceneFileError, SceneFileNotFoundError):
        raise
    except GlphongError as exc:
        raise SceneFileError(f"{path}: {exc}") from None


def _read_toml(path: Path) -> dict:
    if not path.is_file():
        raise SceneFileNotFoundError(f"{path}: no such file")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneFileError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneFileError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise SceneFileError(
            f"{path}: not a scene file: arrays or tables nested too deeply to read "
            f"(a scene file nests a few levels)"
        ) from None


def _given(value) -> str:
    kind = {
        bool: "boolean",
        str: "string",
        int: "integer",
        float: "number",
        list: "array",
        dict: "table",
    }.get(type(value), type(value).__name__)
    text = repr(value)
    return f"{kind} {text if len(text) <= 40 else text[:37] + '...'}"


def _known(table: str, data: dict, keys) -> None:
    unknown = [k for k in data if k not in keys]
    if unknown:
        where = f"{table}.{unknown[0]}" if table else unknown[0]
        raise InvalidValueError(f"{where}: unknown key; expected one of {', '.join(keys)}")


def _table(name: str, value, keys) -> dict | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise InvalidTypeError(f"{name}: expected a table ([{name}]), got {_given(value)}")
    _known(name, value, keys)
    return value


def _mesh_path(path: Path, name, key: str) -> Path:
    return _file_path(path.parent, name, key, path)


def _file_path(folder: Path, name, key: str, path: Path | None = None) -> Path:
    """`name` (a string, relative to the scene file's folder) as an existing file's path."""
    if not isinstance(name, str) or not name:
        raise InvalidTypeError(f"{key}: expected a file path (a string), got {_given(name)}")
    file = Path(name).expanduser()
    if not file.is_absolute():
        file = folder / file
    prefix = f"{path}: " if path is not None else ""
    if not file.exists():
        raise SceneFileNotFoundError(f"{prefix}{key}: {str(file)!r} does not exist")
    if not is_regular(file):  # a FIFO or a device would block the read; a folder is no file
        raise SceneFileError(f"{prefix}{key}: {str(file)!r} is not a regular file")
    return file


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _number(key: str, value, **bounds) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(f"{key}: expected a number, got {_given(value)}")
    return _v.real(key, value, **bounds)


def _vec3(key: str, value, **kw):
    """`validate.vec3` of a TOML value: 3 numbers (no booleans), or one for a colour (grey)."""
    if not _v.grey(value, **kw) and not (
        isinstance(value, (list, tuple))
        and len(value) == 3
        and all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in value)
    ):
        raise InvalidTypeError(f"{key}: expected 3 numbers such as [0, 0, 1], got {_given(value)}")
    return _v.vec3(key, value, **kw)


def _size(value):
    if not (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(x, int) and not isinstance(x, bool) for x in value)
    ):
        raise InvalidTypeError(
            f"size: expected [width, height] in whole pixels such as [640, 480], got {_given(value)}"
        )
    width = _v.integer("size[0] (width)", value[0], low=1, high=MAX_IMAGE_SIDE)
    height = _v.integer("size[1] (height)", value[1], low=1, high=MAX_IMAGE_SIDE)
    if width * height > MAX_CPU_PIXELS:
        raise InvalidValueError(
            f"size: expected at most {MAX_CPU_PIXELS:,} pixels (8192x8192, the largest frame every "
            f"renderer draws), got {width}x{height} ({width * height:,} pixels); a larger frame is "
            f"asked for where it is rendered (glphong render --size WxH, or a Camera's width and height)"
        )
    return width, height


def _shading(data: dict) -> str | None:
    if "shading" not in data:
        return None
    value = data["shading"]
    # A mode of your own (NAME.vert + NAME.frag) is looked up in the render's --shaders folder.
    if value not in FILE_SHADINGS and not (isinstance(value, str) and _MODE_NAME.match(value)):
        raise InvalidValueError(
            f"shading: expected one of {', '.join(map(repr, FILE_SHADINGS))} or the "
            f"name of a mode of your own, got {_given(value)}"
        )
    return value


def _camera(table: dict | None, default: Camera) -> Camera:
    if table is None:
        return default
    fields = {}
    for key in ("eye", "target", "up"):
        if key in table:
            fields[key] = _vec3(f"camera.{key}", table[key])
    for key in ("near", "far"):
        if key in table:
            fields[key] = _number(f"camera.{key}", table[key], low=0, low_open=True)
    pinhole = [k for k in ("focal", "sensor_width", "sensor_height") if k in table]
    projection = table.get("projection", "perspective")
    if projection not in ("perspective", "orthographic"):
        raise InvalidValueError(
            f"camera.projection: expected 'perspective' or 'orthographic', got {_given(projection)}"
        )
    if projection == "orthographic" or "height" in table:
        if projection != "orthographic":
            raise InvalidValueError(
                'camera.height: applies to projection = "orthographic", got a perspective camera'
            )
        given = [k for k in ["fov"] + pinhole if k in table]
        if given:
            raise InvalidValueError(
                f"camera.{given[0]}: an orthographic camera takes height, not a field of view"
            )
        if "height" not in table:
            raise InvalidValueError(
                "camera.height: missing; an orthographic camera needs the "
                "view's full height in world units, such as height = 2"
            )
        fields["height_world"] = _number("camera.height", table["height"], low=0, low_open=True)
        fields["projection"] = "orthographic"
        for key in ("near", "far"):  # an orthographic view may start behind the eye
            if key in table:
                fields[key] = _number(f"camera.{key}", table[key])
        return replace(default, **fields)
    if pinhole and "fov" in table:
        raise InvalidValueError(
            f"camera.fov, camera.{pinhole[0]}: expected either fov or a pinhole "
            f"(focal, sensor_width, sensor_height), got both"
        )
    if pinhole:
        if len(pinhole) != 3:
            missing = [k for k in ("focal", "sensor_width", "sensor_height") if k not in table]
            raise InvalidValueError(
                f"camera.{missing[0]}: missing; a pinhole camera needs focal, sensor_width and sensor_height"
            )
        focal, sw, sh = (_number(f"camera.{k}", table[k], low=0, low_open=True) for k in pinhole)
        camera = replace(default, **fields)
        return Camera.pinhole(
            camera.eye,
            camera.target,
            camera.up,
            focal,
            sw,
            sh,
            camera.width,
            camera.height,
            near=camera.near,
            far=camera.far,
        )
    if "fov" in table:
        fields["fov_y"] = _number("camera.fov", table["fov"], low=0, high=180, low_open=True, high_open=True)
    return replace(default, **fields)


def _material(table: dict | None, base: Material, folder: Path, where: str, path: Path) -> Material:
    """The material of one part: the file's own (OBJ + MTL, glTF) with the table's keys
    replacing its values, or, for a mesh file without materials, the table over `Material`'s
    defaults. An `opacity` below 1 without `alpha_mode` blends. `texture`,
    `emissive_texture`, `normal_texture`, `specular_texture` and `shininess_texture` are image
    files relative to the scene file (an emissive texture without `emissive` emits its texels
    as they are, emissive = 1), each sampled as the table's wrap, mipmaps and uv keys say."""
    if base is MESH_FILE_MATERIAL:
        base = Material()
    if table is None:
        return base
    fields: dict[str, Any] = {
        k: _number(f"{where}.{k}", table[k], low=0) for k in MATERIAL_KEYS[:4] if k in table
    }
    for key in ("color", "emissive"):
        if key in table:
            fields[key] = _vec3(f"{where}.{key}", table[key], unit_range=True)
    for key in ("opacity", "alpha_cutoff"):
        if key in table:
            fields[key] = _number(f"{where}.{key}", table[key], low=0, high=1)
    if "normal_scale" in table:
        fields["normal_scale"] = _number(f"{where}.normal_scale", table["normal_scale"])
    if "alpha_mode" in table:
        if table["alpha_mode"] not in ALPHA_MODES:
            raise InvalidValueError(
                f"{where}.alpha_mode: expected one of {', '.join(map(repr, ALPHA_MODES))}, "
                f"got {_given(table['alpha_mode'])}"
            )
        fields["alpha_mode"] = table["alpha_mode"]
    elif fields.get("opacity", 1.0) < 1 and base.alpha_mode == "opaque":
        fields["alpha_mode"] = "blend"  # an opacity below 1 is meant to show
    if "two_sided" in table:
        if not isinstance(table["two_sided"], bool):
            raise InvalidTypeError(
                f"{where}.two_sided: expected true or false, got {_given(table['two_sided'])}"
            )
        fields["two_sided"] = table["two_sided"]
    settings = _texture_settings(table, where)
    given = [k for k in TEXTURE_SETTINGS if k in table]
    for key in TEXTURE_KEYS:
        if key in table:
            fields[key] = _texture(
                _file_path(folder, table[key], f"{where}.{key}", path), settings, f"{where}.{key}"
            )
        elif given and getattr(base, key) is not None:
            # the mesh file's texture, with the settings the table gives in place of its own
            old = getattr(base, key)
            fields[key] = Texture(
                old.image,
                settings["wrap"] if "wrap" in table else old.wrap,
                settings["mipmaps"] if "mipmaps" in table else old.mipmaps,
                settings["uv_transform"] if _uv(table) else old.uv_transform,
            )
    if given and all(fields.get(k, getattr(base, k)) is None for k in TEXTURE_KEYS):
        raise InvalidValueError(f"{where}.{given[0]}: applies to a texture, and this material has none")
    if "emissive_texture" in table and "emissive" not in table and not base.emits:
        fields["emissive"] = (1.0, 1.0, 1.0)  # the texture is the emission
    return replace(base, **fields)


#: The keys of a [material] table that name image files.
TEXTURE_KEYS = ("texture", "emissive_texture", "normal_texture", "specular_texture", "shininess_texture")
#: The keys of a [material] table that say how its textures are sampled.
TEXTURE_SETTINGS = ("wrap", "mipmaps", "uv_transform", "uv_offset", "uv_rotate", "uv_scale")
_UV_KEYS = ("uv_offset", "uv_rotate", "uv_scale")


def _number_rows(key: str, value, rows: int, columns: int, example: str) -> list:
    """`value` when it is `rows` lists of `columns` numbers (a matrix key), else an error naming
    `key` with an `example`."""
    if not (
        isinstance(value, list)
        and len(value) == rows
        and all(
            isinstance(row, list) and len(row) == columns and all(_is_number(x) for x in row) for row in value
        )
    ):
        raise InvalidTypeError(
            f"{key}: expected {rows} rows of {columns} numbers, such as {example}, got {_given(value)}"
        )
    return value


def _uv(table: dict) -> bool:
    """Whether the table gives a uv transform (`uv_transform` or any of offset/rotate/scale)."""
    return "uv_transform" in table or any(k in table for k in _UV_KEYS)


def _texture_settings(table: dict, where: str) -> dict:
    """`Texture`'s wrap, mipmaps and uv_transform from a [material] table's keys (defaults
    where it gives none): `uv_transform` a 2 x 3 matrix, or `uv_offset` [du, dv], `uv_rotate`
    (degrees) and `uv_scale` (s or [su, sv]) composed as `material.uv_matrix` does."""
    wrap = table.get("wrap", "repeat")
    if wrap not in WRAP_MODES:
        raise InvalidValueError(
            f"{where}.wrap: expected one of {', '.join(map(repr, WRAP_MODES))}, got {_given(wrap)}"
        )
    mipmaps = table.get("mipmaps", True)
    if not isinstance(mipmaps, bool):
        raise InvalidTypeError(f"{where}.mipmaps: expected true or false, got {_given(mipmaps)}")
    parts = [k for k in _UV_KEYS if k in table]
    matrix = None
    if "uv_transform" in table:
        if parts:
            raise InvalidValueError(
                f"{where}.uv_transform, {where}.{parts[0]}: expected either a uv_transform "
                f"matrix or uv_offset/uv_rotate/uv_scale, got both"
            )
        value = _number_rows(f"{where}.uv_transform", table["uv_transform"], 2, 3, "[[1, 0, 0.5], [0, 1, 0]]")
        matrix = _v.as_array(f"{where}.uv_transform", value, (2, 3))
    elif parts:
        offset, scale = table.get("uv_offset", [0, 0]), table.get("uv_scale", 1)
        if not (isinstance(offset, list) and len(offset) == 2 and all(_is_number(x) for x in offset)):
            raise InvalidTypeError(
                f"{where}.uv_offset: expected [du, dv] such as [0.5, 0], got {_given(offset)}"
            )
        if not (
            _is_number(scale)
            or isinstance(scale, list)
            and len(scale) == 2
            and all(_is_number(x) for x in scale)
        ):
            raise InvalidTypeError(
                f"{where}.uv_scale: expected s or [su, sv] such as [2, 1], got {_given(scale)}"
            )
        rotate = _number(f"{where}.uv_rotate", table.get("uv_rotate", 0))
        with _v.renamed({"uv offset": f"{where}.uv_offset", "uv scale": f"{where}.uv_scale"}):
            matrix = uv_matrix(offset, rotate, scale)
    return {"wrap": wrap, "mipmaps": mipmaps, "uv_transform": matrix}


def _texture(file: Path, settings: dict, key: str) -> Texture:
    from PIL import Image, UnidentifiedImageError

    from .readers.meshes import texture_from_image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # the size is checked
            with Image.open(file) as image:
                return texture_from_image(image, **settings)
    except (OSError, UnidentifiedImageError, SyntaxError, EOFError) as exc:
        raise InvalidValueError(f"{key}: {str(file)!r} is not an image Pillow reads ({exc})") from None
    except Image.DecompressionBombError as exc:
        raise InvalidValueError(f"{key}: {str(file)!r} is too large to read ({exc})") from None
    except InvalidValueError as exc:
        raise InvalidValueError(f"{key}: {str(file)!r}: {str(exc).removeprefix('texture: ')}") from None


def _lights(items) -> tuple:
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        raise InvalidTypeError(f"lights: expected an array of tables ([[lights]]), got {_given(items)}")
    lights: list = []
    for i, table in enumerate(items):
        where = f"lights[{i}]"
        _known(where, table, LIGHT_KEYS)
        kind = table.get("type", "point")
        if kind not in LIGHT_TYPES:
            raise InvalidValueError(
                f"{where}.type: expected one of {', '.join(map(repr, LIGHT_TYPES))}, got {_given(kind)}"
            )
        space = table.get("space", "world")
        if space not in ("world", "camera"):
            raise InvalidValueError(f"{where}.space: expected 'world' or 'camera', got {_given(space)}")
        intensity = _vec3(f"{where}.intensity", table.get("intensity", 1.0), nonnegative=True)
        shadow = table.get("shadow", False)
        if not isinstance(shadow, bool):
            raise InvalidTypeError(f"{where}.shadow: expected true or false, got {_given(shadow)}")
        reach = None
        if "range" in table:
            if kind == "directional":
                raise InvalidValueError(
                    f"{where}.range: applies to a point or spot light, this one is type = 'directional'"
                )
            reach = _number(f"{where}.range", table["range"], low=0, low_open=True)
        if kind != "spot":
            for key in ("inner_cone", "outer_cone"):
                if key in table:
                    raise InvalidValueError(
                        f"{where}.{key}: applies to a spot light, this one is type = {kind!r}"
                    )
        if kind == "spot":
            for needed in ("position", "direction"):
                if needed not in table:
                    raise InvalidValueError(f"{where}.{needed}: missing; expected 3 numbers")
            position = _vec3(f"{where}.position", table["position"])
            direction = _vec3(f"{where}.direction", table["direction"])
            attenuation = _vec3(f"{where}.attenuation", table.get("attenuation", [1.0, 0.0, 0.0]))
            inner = _number(f"{where}.inner_cone", table.get("inner_cone", 0.0), low=0, high=90)
            outer = _number(f"{where}.outer_cone", table.get("outer_cone", 45.0), low=0, high=90)
            renames = {
                "light direction": f"{where}.direction",
                "light attenuation": f"{where}.attenuation",
                "inner_cone": f"{where}.inner_cone",
            }
            with _v.renamed(renames):
                lights.append(
                    SpotLight(position, direction, intensity, inner, outer, attenuation, space, reach, shadow)
                )
            continue
        needed, other = ("position", "direction") if kind == "point" else ("direction", "position")
        if other in table:
            wanted = "directional" if kind == "point" else "point"
            raise InvalidValueError(
                f"{where}.{other}: applies to a {wanted} light, this one is type = {kind!r}"
            )
        if needed not in table:
            raise InvalidValueError(f"{where}.{needed}: missing; expected 3 numbers")
        vector = _vec3(f"{where}.{needed}", table[needed])
        if kind == "directional":
            if "attenuation" in table:
                raise InvalidValueError(
                    f"{where}.attenuation: applies to a point light, this one is type = 'directional'"
                )
            with _v.renamed({"light direction": f"{where}.direction"}):
                lights.append(DirectionalLight(vector, intensity, space, shadow))
            continue
        attenuation = _vec3(f"{where}.attenuation", table.get("attenuation", [1.0, 0.0, 0.0]))
        with _v.renamed({"light attenuation": f"{where}.attenuation"}):
            lights.append(PointLight(vector, intensity, attenuation, space, reach, shadow))
    return tuple(lights)
