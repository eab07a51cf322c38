"""Reading mesh files (OBJ+MTL, glTF/GLB, PLY, STL, OFF) into `Object`s through `glphong.readers`:
the suffix chooses the reader, vertices are merged and split at a crease angle, and a file
with no camera of its own gets the default framing. `glphong.loader.load_scene` reads any
scene input by its suffix."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import (
    GlphongError,
    InvalidValueError,
    SceneFileError,
    SceneFileNotFoundError,
)
from .normals import face_normals
from .scene import Mesh, Object, Scene
from .scene import default_lights as camera_lights

if TYPE_CHECKING:
    from .readers.gltf_nodes import FileCamera
from .framing import framed_scene
from .output_files import PathLike
from .readers.meshes import from_trimesh_scene

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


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
    objects, camera, _ = _load_file(path, crease_angle)
    return objects, camera


def _load_file(path: PathLike, crease_angle: float | None):
    """(objects, camera, lights) of a mesh file (`load_objects`); lights: those a glTF file's
    nodes place (``KHR_lights_punctual``), None where the file places none."""
    path = Path(path)
    if not path.is_file():
        raise SceneFileNotFoundError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in (".gltf", ".glb", ".obj"):
        from .readers.meshes import MESH_FILE_MATERIAL

        return (Object(_single_mesh(path, crease_angle), MESH_FILE_MATERIAL),), None, None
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
    camera = lights = None
    try:
        if suffix in (".gltf", ".glb"):
            from .readers.gltf import GltfError, read_gltf

            try:
                contents = read_gltf(path, loaded)
            except GltfError as exc:
                raise SceneFileError(f"{path}: {exc}") from None
            objects, camera, lights = contents.objects, contents.camera, contents.lights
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
    return objects, camera, lights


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
    default); lit by the lights a glTF file's nodes place (``KHR_lights_punctual``,
    docs/conventions.md section 13) and nothing else, else by the camera-fixed rig
    `glphong.scene.default_lights` (it stays in front as the camera moves). A file of one
    untransformed mesh gives a one-mesh scene (its material is `scene.material`). width,
    height: the picture's size; None: `DEFAULT_SIDE` pixels on
    the longer side, at the aspect ratio the file's camera gives (glTF ``aspectRatio``), else
    square. A file camera keeps its place and its vertical field of view at any size (and
    takes `fov_y` where one is given)."""
    objects, file_camera, file_lights = _load_file(path, crease_angle)
    lights = camera_lights() if file_lights is None else file_lights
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
        scene = framed_scene(one.mesh, width, height, lights=lights, material=one.material, fov_y=framing)
    else:
        scene = framed_scene(objects, width, height, lights=lights, fov_y=framing)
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
