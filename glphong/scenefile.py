"""Scene files: a mesh with its camera, lights, material and render settings, in TOML.

    # scene.toml: every key but `mesh` is optional
    mesh = "bunny.ply"              # relative to this file; OBJ, PLY, STL, OFF, GLB, glTF
    shading = "phong"               # phong | gouraud | flat | a mode of your own in --shaders DIR
                                    # (glphong render's --shading wins)
    size = [640, 480]               # width, height in pixels
    ambient = [0.2, 0.2, 0.2]       # the formula's Ia (a number means grey)
    background = [0, 0, 0]

    [camera]                        # missing keys: the framing of glphong.io.default_camera
    eye = [0, 0.1, 0.4]
    target = [0, 0.1, 0]
    up = [0, 1, 0]
    fov = 35                        # vertical field of view in degrees, or a pinhole:
    # focal = 70, sensor_width = 15, sensor_height = 15
    # near = 0.01, far = 10

    [material]
    ka = 0.1, kd = 0.8, ks = 0.5, shininess = 32
    color = [0.8, 0.8, 0.8]         # used where the mesh has no vertex colours

    [[lights]]                      # repeat for more; no [[lights]] at all: the default rig
    position = [1, 1, 1]
    intensity = [1, 1, 1]

`load_toml_scene` gives the `Scene`; `read_scene_file` also gives the render settings (the
shading). Unknown keys and wrong types raise `SceneFileError` naming the file and the key.
"""

from __future__ import annotations

import numbers
import os
import re
import sys
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional, Union

from . import validate as _v
from .errors import (GlphongError, InvalidTypeError, InvalidValueError, SceneFileError,
                     SceneFileNotFoundError)
from .scene import Camera, Material, PointLight, Scene

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python < 3.11 only
    import tomli as tomllib

PathLike = Union[str, os.PathLike]

#: The keys each table may hold.
TOP_KEYS = ("mesh", "shading", "size", "ambient", "background", "camera", "material", "lights")
CAMERA_KEYS = ("eye", "target", "up", "fov", "focal", "sensor_width", "sensor_height", "near", "far")
MATERIAL_KEYS = ("ka", "kd", "ks", "shininess", "color")
LIGHT_KEYS = ("position", "intensity")
#: The built-in shading modes (a file may also name a mode of your own, drawn with --shaders DIR).
FILE_SHADINGS = ("phong", "gouraud", "flat")
_MODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")


@dataclass(frozen=True)
class SceneFile:
    """A scene file read: the `scene` (its size applied to the camera) and the render
    settings it names. shading: the file's shading mode, or None where it names none."""

    path: Path
    scene: Scene
    shading: Optional[str] = None


def load_toml_scene(path: PathLike) -> Scene:
    """The `Scene` a ``.toml`` scene file describes (see the module docstring)."""
    return read_scene_file(path).scene


def scene_file_shading(path: Optional[PathLike]) -> Optional[str]:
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
    and the key: unknown keys, wrong types or ranges, a mesh that does not exist."""
    from .io import default_camera, default_lights, load_mesh

    path = Path(path)
    data = _read_toml(path)
    with _naming(path):
        _known("", data, TOP_KEYS)
        mesh_path = _mesh_path(path, data)
        shading = _shading(data)
        width, height = _size(data.get("size", [512, 512]))
        camera_table = _table("camera", data.get("camera"), CAMERA_KEYS)
        material = _material(_table("material", data.get("material"), MATERIAL_KEYS))
        lights = _lights(data["lights"]) if "lights" in data else None
        ambient = _vec3("ambient", data.get("ambient", [0.2, 0.2, 0.2]), nonnegative=True)
        background = _vec3("background", data.get("background", [0.0, 0.0, 0.0]), unit_range=True)
    try:
        mesh = load_mesh(mesh_path)
    except GlphongError as exc:
        kind = SceneFileNotFoundError if isinstance(exc, FileNotFoundError) else SceneFileError
        raise kind(f"{path}: mesh: {exc}") from None
    with _naming(path):
        camera = _camera(camera_table, default_camera(mesh, width, height))
        if lights is None:
            lights = default_lights(mesh)
        scene = Scene(mesh, camera, lights, material, ambient=ambient, background=background)
    return SceneFile(path, scene, shading)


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


def _given(value) -> str:
    kind = {bool: "boolean", str: "string", int: "integer", float: "number", list: "array",
            dict: "table"}.get(type(value), type(value).__name__)
    text = repr(value)
    return f"{kind} {text if len(text) <= 40 else text[:37] + '...'}"


def _known(table: str, data: dict, keys) -> None:
    unknown = [k for k in data if k not in keys]
    if unknown:
        where = f"{table}.{unknown[0]}" if table else unknown[0]
        raise InvalidValueError(f"{where}: unknown key; expected one of {', '.join(keys)}")


def _table(name: str, value, keys) -> Optional[dict]:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise InvalidTypeError(f"{name}: expected a table ([{name}]), got {_given(value)}")
    _known(name, value, keys)
    return value


def _mesh_path(path: Path, data: dict) -> Path:
    if "mesh" not in data:
        raise InvalidValueError('mesh: missing; expected the path of a mesh file, such as '
                                'mesh = "model.ply"')
    name = data["mesh"]
    if not isinstance(name, str) or not name:
        raise InvalidTypeError(f"mesh: expected a file path (a string), got {_given(name)}")
    mesh_path = Path(name).expanduser()
    if not mesh_path.is_absolute():
        mesh_path = path.parent / mesh_path
    if not mesh_path.is_file():
        raise SceneFileNotFoundError(f"{path}: mesh: {str(mesh_path)!r} does not exist")
    return mesh_path


def _number(key: str, value, **bounds) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(f"{key}: expected a number, got {_given(value)}")
    return _v.real(key, value, **bounds)


def _vec3(key: str, value, **kw):
    """`validate.vec3` of a TOML value: 3 numbers (no booleans), or one for a colour (grey)."""
    if not _v.grey(value, **kw) and not (isinstance(value, (list, tuple)) and len(value) == 3 and all(
            isinstance(x, numbers.Real) and not isinstance(x, bool) for x in value)):
        raise InvalidTypeError(f"{key}: expected 3 numbers such as [0, 0, 1], got {_given(value)}")
    return _v.vec3(key, value, **kw)


def _size(value):
    if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(
            isinstance(x, int) and not isinstance(x, bool) for x in value)):
        raise InvalidTypeError(f"size: expected [width, height] in whole pixels such as [640, 480], "
                             f"got {_given(value)}")
    return (_v.integer("size[0] (width)", value[0], low=1),
            _v.integer("size[1] (height)", value[1], low=1))


def _shading(data: dict) -> Optional[str]:
    if "shading" not in data:
        return None
    value = data["shading"]
    # A mode of your own (NAME.vert + NAME.frag) is looked up in the render's --shaders folder.
    if value not in FILE_SHADINGS and not (isinstance(value, str) and _MODE_NAME.match(value)):
        raise InvalidValueError(f"shading: expected one of {', '.join(map(repr, FILE_SHADINGS))} or the "
                                f"name of a mode of your own, got {_given(value)}")
    return value


def _camera(table: Optional[dict], default: Camera) -> Camera:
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
    if pinhole and "fov" in table:
        raise InvalidValueError(f"camera.fov, camera.{pinhole[0]}: expected either fov or a pinhole "
                             f"(focal, sensor_width, sensor_height), got both")
    if pinhole:
        if len(pinhole) != 3:
            missing = [k for k in ("focal", "sensor_width", "sensor_height") if k not in table]
            raise InvalidValueError(f"camera.{missing[0]}: missing; a pinhole camera needs focal, "
                                 f"sensor_width and sensor_height")
        focal, sw, sh = (_number(f"camera.{k}", table[k], low=0, low_open=True) for k in pinhole)
        camera = replace(default, **fields)
        return Camera.pinhole(camera.eye, camera.target, camera.up, focal, sw, sh, camera.width,
                              camera.height, near=camera.near, far=camera.far)
    if "fov" in table:
        fields["fov_y"] = _number("camera.fov", table["fov"], low=0, high=180, low_open=True,
                                  high_open=True)
    return replace(default, **fields)


def _material(table: Optional[dict]) -> Material:
    if table is None:
        return Material()
    fields = {k: _number(f"material.{k}", table[k], low=0) for k in MATERIAL_KEYS[:4] if k in table}
    if "color" in table:
        fields["color"] = _vec3("material.color", table["color"], unit_range=True)
    return Material(**fields)


def _lights(items) -> tuple:
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        raise InvalidTypeError(f"lights: expected an array of tables ([[lights]]), got {_given(items)}")
    lights = []
    for i, table in enumerate(items):
        _known(f"lights[{i}]", table, LIGHT_KEYS)
        if "position" not in table:
            raise InvalidValueError(f"lights[{i}].position: missing; expected 3 numbers")
        lights.append(PointLight(_vec3(f"lights[{i}].position", table["position"]),
                                 _vec3(f"lights[{i}].intensity", table.get("intensity", 1.0),
                                       nonnegative=True)))
    return tuple(lights)
