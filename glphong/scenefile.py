"""Scene files: meshes placed as objects, with the camera, lights, materials and render settings, in TOML.

    # scene.toml: every key is optional but the meshes (`mesh`, or [[objects]])
    mesh = "bunny.ply"              # relative to this file; OBJ, PLY, STL, OFF, GLB, glTF
    shading = "phong"               # phong | gouraud | flat | a mode of your own in --shaders DIR
                                    # (glphong render's --shading wins)
    size = [640, 480]               # width, height in pixels (at most 8192x8192 pixels in all;
                                    # glphong render --size asks for more)
    ambient = [0.2, 0.2, 0.2]       # the formula's Ia (a number means grey)
    background = [0, 0, 0]

    [camera]                        # missing keys: the framing of glphong.framing.default_camera
    eye = [0, 0.1, 0.4]
    target = [0, 0.1, 0]
    up = [0, 1, 0]
    fov = 35                        # vertical field of view in degrees, or a pinhole:
    # focal = 70, sensor_width = 15, sensor_height = 15
    # projection = "orthographic", height = 2   (the view's full height in world units)
    # near = 0.01, far = 10

    [material]                      # the material of `mesh`
    ka = 0.1, kd = 0.8, ks = 0.5, shininess = 32
    color = [0.8, 0.8, 0.8]         # used where the mesh has no vertex colours
    # texture = "wood.png", wrap = "repeat" (or "clamp", "mirror"), two_sided = false

    [[lights]]                      # repeat for more; no [[lights]] at all: the default rig
    type = "point"                  # the default; position, intensity, attenuation = [c, l, q],
    position = [1, 1, 1]            #   space = "world" | "camera"
    intensity = [1, 1, 1]
    # type = "directional", direction = [-1, -1, -1]  (the way the light travels)

Instead of `mesh` (and [material]), any number of objects, drawn together:

    [[objects]]
    mesh = "floor.obj"              # each part of the file (OBJ material groups, glTF nodes)
    name = "floor"                  #   becomes an object placed by this entry's transform
    scale = [4, 1, 4]               # transform = [[4x4 rows]], or any of translate = [x, y, z],
    translate = [0, -1, 0]          #   rotate = [degrees, ax, ay, az], scale = s or [sx, sy, sz],
    [objects.material]              #   composed as translate @ rotate @ scale
    color = [0.5, 0.5, 0.5]         # keys as [material]; they override the file's materials

A mesh file that brings its own materials (OBJ + MTL, glTF) keeps them except for the keys
given; one without (PLY, STL, OFF, OBJ without MTL) takes the table, with `Material`'s defaults.

`load_toml_scene` gives the `Scene`; `read_scene_file` also gives the render settings (the
shading). Unknown keys and wrong types raise `SceneFileError` naming the file, the table and
the key, what was expected and what was given.
"""

from __future__ import annotations

import numbers
import os
import re
import sys
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Union

import numpy as np

from . import transforms
from . import validate as _v
from .errors import GlphongError, InvalidTypeError, InvalidValueError, SceneFileError, SceneFileNotFoundError
from .framing import default_camera
from .limits import MAX_CPU_PIXELS
from .mesh_files import load_objects
from .readers.files import is_regular, warn
from .readers.meshes import MESH_FILE_MATERIAL
from .scene import (
    MAX_IMAGE_SIDE,
    WRAP_MODES,
    Camera,
    DirectionalLight,
    Material,
    Object,
    PointLight,
    Scene,
    Texture,
    default_lights,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python < 3.11 only
    import tomli as tomllib

PathLike = Union[str, os.PathLike]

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
MATERIAL_KEYS = ("ka", "kd", "ks", "shininess", "color", "texture", "wrap", "two_sided")
OBJECT_KEYS = ("mesh", "name", "transform", "translate", "rotate", "scale", "material")
LIGHT_KEYS = ("type", "position", "direction", "intensity", "attenuation", "space")
LIGHT_TYPES = ("point", "directional")
#: The built-in shading modes (a file may also name a mode of your own, drawn with --shaders DIR).
FILE_SHADINGS = ("phong", "gouraud", "flat")
_MODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")


@dataclass(frozen=True)
class SceneFile:
    """A scene file read: the `scene` (its size applied to the camera) and the render
    settings it names. shading: the file's shading mode, or None where it names none."""

    path: Path
    scene: Scene
    shading: str | None = None


def load_toml_scene(path: PathLike) -> Scene:
    """The `Scene` a ``.toml`` scene file describes (see the module docstring)."""
    return read_scene_file(path).scene


def scene_file_shading(path: PathLike | None) -> str | None:
    """The shading a ``.toml`` scene file names; None for other inputs or when it names none.
    Reads only the TOML (no mesh), so ``glphong render`` can ask after loading the scene."""
    if path is None or Path(path).suffix.lower() != ".toml":
        return None
    path = Path(path)
    data = _read_toml(path)
    with _naming(path):
        return _shading(data)


def read_scene_file(path: PathLike) -> SceneFile:
    """Read a ``.toml`` scene file: the scene and its render settings. Errors name the file
    and the key: unknown keys, wrong types or ranges, a mesh or texture that does not exist."""
    path = Path(path)
    data = _read_toml(path)
    with _naming(path):
        _known("", data, TOP_KEYS)
        entries = _entries(path, data)
        shading = _shading(data)
        width, height = _size(data.get("size", [512, 512]))
        camera_table = _table("camera", data.get("camera"), CAMERA_KEYS)
        lights = _lights(data["lights"]) if "lights" in data else None
        ambient = _vec3("ambient", data.get("ambient", [0.2, 0.2, 0.2]), nonnegative=True)
        background = _vec3("background", data.get("background", [0.0, 0.0, 0.0]), unit_range=True)
    objects: list[Object] = []
    loaded: dict = {}  # a file placed by several entries is read once: its meshes are shared
    for entry in entries:
        try:
            if entry.mesh.resolve() not in loaded:
                loaded[entry.mesh.resolve()] = load_objects(entry.mesh)[0]
            parts = loaded[entry.mesh.resolve()]
        except GlphongError as exc:
            kind = SceneFileNotFoundError if isinstance(exc, FileNotFoundError) else SceneFileError
            raise kind(f"{path}: {entry.where}mesh: {exc}") from None
        with _naming(path):
            objects.extend(entry.place(parts))
    with _naming(path):
        if (
            len(objects) == 1
            and entries[0].bare
            and np.array_equal(np.asarray(objects[0].transform), np.eye(4))
        ):
            # one mesh, as scene files have always had it: the material is the scene's
            probe = Scene(objects[0].mesh, _PROBE_CAMERA, (), objects[0].material)
        else:
            probe = Scene(objects, _PROBE_CAMERA, ())
        camera = _camera(camera_table, default_camera(probe, width, height))
        if lights is None:
            lights = default_lights()  # the camera-fixed rig a scene without lights gets
        scene = Scene(probe.objects, camera, lights, probe.material, ambient=ambient, background=background)
    return SceneFile(path, scene, shading)


#: Stands in for the camera while the bounds of the objects are taken for the default framing.
_PROBE_CAMERA = Camera((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class _Entry:
    """One mesh to place: its file, the entry's transform, material table and name."""

    mesh: Path
    where: str  # "objects[2]." or "" (the top-level mesh), for messages
    transform: np.ndarray | None
    material: dict | None
    folder: Path
    file: Path  # the scene file, for messages
    name: str | None = None
    bare: bool = False  # the top-level `mesh` with no transform

    def place(self, parts) -> list[Object]:
        placed = []
        warned = False
        for part in parts:
            material = _material(
                self.material,
                part.material,
                self.folder,
                f"{self.where}material" if self.where else "material",
                self.file,
            )
            if (
                not warned
                and isinstance(self.material, dict)
                and "texture" in self.material
                and part.mesh.uv is None
            ):
                warn(
                    f"{self.file}: {self.where}material.texture: the mesh {self.mesh.name!r} has no "
                    f"texture coordinates (uv), so the texture is not used; it draws in its colour"
                )
                warned = True
            transform = part.transform if self.transform is None else self.transform @ part.transform
            name = (
                self.name
                if self.name is not None and len(parts) == 1
                else (f"{self.name}/{part.name}" if self.name is not None else part.name)
            )
            placed.append(Object(part.mesh, material, transform, name=name))
        return placed


def _entries(path: Path, data: dict) -> list[_Entry]:
    if "mesh" in data and "objects" in data:
        raise InvalidValueError("mesh, objects: expected either mesh (one mesh) or [[objects]], got both")
    if "objects" not in data:
        if "mesh" not in data:
            raise InvalidValueError(
                "mesh: missing; expected the path of a mesh file, such as "
                'mesh = "model.ply", or [[objects]] tables'
            )
        table = _table("material", data.get("material"), MATERIAL_KEYS)
        return [_Entry(_mesh_path(path, data["mesh"], "mesh"), "", None, table, path.parent, path, bare=True)]
    if "material" in data:
        raise InvalidValueError(
            "material: applies to the top-level mesh; with [[objects]], give "
            "each object its [objects.material]"
        )
    items = data["objects"]
    if not isinstance(items, list) or not items or not all(isinstance(t, dict) for t in items):
        raise InvalidTypeError(f"objects: expected an array of tables ([[objects]]), got {_given(items)}")
    entries = []
    for i, table in enumerate(items):
        where = f"objects[{i}]"
        _known(where, table, OBJECT_KEYS)
        if "mesh" not in table:
            raise InvalidValueError(
                f'{where}.mesh: missing; expected the path of a mesh file, such as mesh = "model.ply"'
            )
        name = table.get("name")
        if name is not None and not isinstance(name, str):
            raise InvalidTypeError(f"{where}.name: expected a string, got {_given(name)}")
        material = _table(f"{where}.material", table.get("material"), MATERIAL_KEYS)
        entries.append(
            _Entry(
                _mesh_path(path, table["mesh"], f"{where}.mesh"),
                f"{where}.",
                _object_transform(where, table),
                material,
                path.parent,
                path,
                name,
            )
        )
    return entries


def _object_transform(where: str, table: dict) -> np.ndarray | None:
    """The entry's `transform`, or translate @ rotate @ scale of the keys given (None: none)."""
    parts = [k for k in ("translate", "rotate", "scale") if k in table]
    if "transform" in table:
        if parts:
            raise InvalidValueError(
                f"{where}.transform, {where}.{parts[0]}: expected either a "
                f"transform matrix or translate/rotate/scale, got both"
            )
        value = table["transform"]
        if not (
            isinstance(value, list)
            and len(value) == 4
            and all(
                isinstance(row, list) and len(row) == 4 and all(_is_number(x) for x in row) for row in value
            )
        ):
            raise InvalidTypeError(
                f"{where}.transform: expected 4 rows of 4 numbers, such as "
                f"[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], got "
                f"{_given(value)}"
            )
        from .scene import _transform

        with _v.renamed({"transform": f"{where}.transform"}):
            return _transform(np.array(value, dtype=np.float64))
    if not parts:
        return None
    m = np.eye(4)
    if "translate" in table:
        m = m @ transforms.translate(*_vec3(f"{where}.translate", table["translate"]))
    if "rotate" in table:
        value = table["rotate"]
        if not (isinstance(value, list) and len(value) == 4 and all(_is_number(x) for x in value)):
            raise InvalidTypeError(
                f"{where}.rotate: expected [degrees, x, y, z] such as [30, 0, 1, 0], got {_given(value)}"
            )
        if not any(value[1:]):
            raise InvalidValueError(f"{where}.rotate: expected a non-zero axis, got {value[1:]}")
        m = m @ transforms.rotate(float(value[0]), tuple(float(x) for x in value[1:]))
    if "scale" in table:
        value = table["scale"]
        if _is_number(value):
            factors: tuple[float, ...] = (float(value),) * 3
        else:
            factors = tuple(_vec3(f"{where}.scale", value).tolist())
        if any(f == 0 for f in factors):
            raise InvalidValueError(f"{where}.scale: expected non-zero factors, got {value}")
        m = m @ transforms.scale(*factors)
    from .scene import _transform

    with _v.renamed({"transform": ", ".join(f"{where}.{k}" for k in parts)}):
        return _transform(m)  # checked as a given matrix is (a scale of 1e308 cannot be drawn)


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


# -- reading and checking ------------------------------------------------------------------------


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
    defaults. `texture` is an image file relative to the scene file."""
    if base is MESH_FILE_MATERIAL:
        base = Material()
    if table is None:
        return base
    fields: dict[str, Any] = {
        k: _number(f"{where}.{k}", table[k], low=0) for k in MATERIAL_KEYS[:4] if k in table
    }
    if "color" in table:
        fields["color"] = _vec3(f"{where}.color", table["color"], unit_range=True)
    if "two_sided" in table:
        if not isinstance(table["two_sided"], bool):
            raise InvalidTypeError(
                f"{where}.two_sided: expected true or false, got {_given(table['two_sided'])}"
            )
        fields["two_sided"] = table["two_sided"]
    wrap = table.get("wrap", "repeat")
    if wrap not in WRAP_MODES:
        raise InvalidValueError(
            f"{where}.wrap: expected one of {', '.join(map(repr, WRAP_MODES))}, got {_given(wrap)}"
        )
    if "texture" in table:
        fields["texture"] = _texture(
            _file_path(folder, table["texture"], f"{where}.texture", path), wrap, f"{where}.texture"
        )
    elif "wrap" in table:
        if base.texture is None:
            raise InvalidValueError(f"{where}.wrap: applies to a texture, and this material has none")
        fields["texture"] = Texture(base.texture.image, wrap)
    return replace(base, **fields)


def _texture(file: Path, wrap: str, key: str) -> Texture:
    from PIL import Image, UnidentifiedImageError

    from .readers.meshes import texture_from_image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # the size is checked
            with Image.open(file) as image:
                return texture_from_image(image, wrap)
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
                lights.append(DirectionalLight(vector, intensity, space))
            continue
        attenuation = _vec3(f"{where}.attenuation", table.get("attenuation", [1.0, 0.0, 0.0]))
        with _v.renamed({"light attenuation": f"{where}.attenuation"}):
            lights.append(PointLight(vector, intensity, attenuation, space))
    return tuple(lights)
