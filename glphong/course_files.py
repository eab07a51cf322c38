"""The course's ``.npy`` scenes (docs/conventions.md section 7): read through the restricted
unpickler of `glphong.readers.course`, checked key by key, turned into a `Scene` framed as the
course frames it, and written back from a `Scene`."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from . import validate as _v
from .errors import (
    GlphongError,
    InvalidValueError,
    SceneFileError,
    SceneFileNotFoundError,
)
from .output_files import PathLike
from .readers.course import read_npy
from .scene import Camera, Material, Mesh, PointLight, Scene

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
