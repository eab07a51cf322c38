"""`load_scene`: any scene input by its suffix (over `glphong.mesh_files`, `course_files`, `scenefile`).

A module of its own so that the readers stay below it: `glphong.mesh_files`, `glphong.course_files`
and `glphong.scenefile` (TOML, which reads its meshes through `glphong.mesh_files`) import nothing here.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Union

from .course_files import load_course_scene
from .errors import InvalidTypeError, SceneFileError, SceneFileNotFoundError
from .mesh_files import DEFAULT_CREASE_ANGLE, MESH_SUFFIXES, mesh_file_scene
from .scene import Scene

PathLike = Union[str, os.PathLike]


def load_scene(
    path: PathLike,
    *,
    width: int | None = None,
    height: int | None = None,
    crease_angle: float | None = DEFAULT_CREASE_ANGLE,
) -> Scene:
    """Read a scene: a mesh file (glTF/GLB with its node tree, materials and camera; OBJ with
    its MTL; PLY, STL, OFF), seen from the file's camera or framed around all its objects for
    a `width` x `height` image (None: 512 pixels on the longer side, at the aspect ratio of
    the file's camera where it gives one, else square) and lit by the camera-fixed default rig
    (`glphong.mesh_files.mesh_file_scene`), its meshes without normals merged and split at
    `crease_angle` as `glphong.mesh_files.load_mesh` does; a course ``.npy`` scene (docs/conventions.md
    section 7); or a ``.toml`` scene file (`glphong.scenefile`) (these two give their own
    size). Errors name the file and what is wrong."""
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidTypeError(f"path: expected a file path, got {type(path).__name__}")
    path = Path(path)
    if not path.exists():
        raise SceneFileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise SceneFileError(f"{path}: is a folder, expected a scene or mesh file")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        return load_course_scene(path)
    if suffix == ".toml":
        from .scenefile import load_toml_scene

        return load_toml_scene(path)
    if suffix in MESH_SUFFIXES:
        return mesh_file_scene(path, width, height, crease_angle)
    raise SceneFileError(
        f"{path}: unknown file type {suffix or '(none)'!r}; expected one of "
        f".npy, .toml, {', '.join(MESH_SUFFIXES)}"
    )
