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
    # emissive = [0, 0, 0]          # light given off, added after lighting; emissive_texture = "glow.png"
    # opacity = 1, alpha_mode = "opaque" (or "mask", "blend"), alpha_cutoff = 0.5
    # normal_texture = "bumps.png", normal_scale = 1   (a tangent-space normal map)
    # specular_texture = "spec.png" (ks times the texel), shininess_texture = "gloss.png" (n times it)
    # mipmaps = false; uv_offset = [du, dv], uv_rotate = degrees, uv_scale = s or [su, sv]
    #   (T @ R @ S), or uv_transform = [[2x3 rows]]: how every texture of the table is sampled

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

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from . import transforms
from . import validate as _v
from .errors import GlphongError, InvalidTypeError, InvalidValueError, SceneFileError, SceneFileNotFoundError
from .framing import default_camera
from .mesh_files import load_objects
from .readers.files import warn
from .scene import (
    Camera,
    Object,
    Scene,
    default_lights,
)

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover - exercised on Python < 3.11 only
    pass
from .scenefile_tables import (
    CAMERA_KEYS,
    MATERIAL_KEYS,
    OBJECT_KEYS,
    TOP_KEYS,
    _camera,
    _given,
    _is_number,
    _known,
    _lights,
    _material,
    _mesh_path,
    _naming,
    _number_rows,
    _read_toml,
    _shading,
    _size,
    _table,
    _vec3,
)

PathLike = Union[str, os.PathLike]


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
    casts_shadow: bool = True  # docs/conventions.md section 13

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
            placed.append(Object(part.mesh, material, transform, name=name, casts_shadow=self.casts_shadow))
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
        casts = table.get("casts_shadow", True)
        if not isinstance(casts, bool):
            raise InvalidTypeError(f"{where}.casts_shadow: expected true or false, got {_given(casts)}")
        entries.append(
            _Entry(
                _mesh_path(path, table["mesh"], f"{where}.mesh"),
                f"{where}.",
                _object_transform(where, table),
                material,
                path.parent,
                path,
                name,
                casts_shadow=casts,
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
        example = "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]"
        value = _number_rows(f"{where}.transform", table["transform"], 4, 4, example)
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
