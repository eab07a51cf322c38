"""Reading mesh files (through `glphong.readers`) and course ``.npy`` scenes, default framing, and
writing PNG images. `glphong.loader.load_scene` reads any scene input by its suffix."""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Iterator, Optional, Tuple, Union

import numpy as np

from . import validate as _v
from .errors import (GlphongError, InvalidTypeError, InvalidValueError, SceneFileError,
                     SceneFileNotFoundError)
from .scene import Camera, Material, Mesh, Object, PointLight, Scene
from .scene import default_lights as camera_lights

if TYPE_CHECKING:
    from .readers.gltf import FileCamera

PathLike = Union[str, os.PathLike]
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


# -- PNG ------------------------------------------------------------------------------------------

def to_uint8(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) floats in [0, 1] to uint8 with value = round(255 * I) (CONVENTIONS 4)."""
    arr = _v.as_array("image", image, (-1, -1, 3), dtype=np.float64) if not (
        isinstance(image, np.ndarray) and image.dtype == np.uint8) else image
    if arr.dtype == np.uint8 and (arr.ndim != 3 or arr.shape[2] != 3):
        raise InvalidValueError(f"image: expected shape (H, W, 3), got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidValueError(f"image: expected a non-empty image, got shape {arr.shape}")
    if arr.dtype == np.uint8:
        return arr
    if arr.min() < 0 or arr.max() > 1:
        raise InvalidValueError(f"image: expected values in [0, 1], got {arr.min():g} to {arr.max():g}")
    return np.rint(arr * 255.0).astype(np.uint8)


def encode_png(image: np.ndarray) -> bytes:
    """The bytes of an 8-bit RGB PNG of `image` ((H, W, 3) float in [0, 1], or uint8)."""
    import io as _io

    from PIL import Image

    buf = _io.BytesIO()
    Image.fromarray(np.ascontiguousarray(to_uint8(image)), "RGB").save(buf, format="PNG")
    return buf.getvalue()


def save_png(image: np.ndarray, path: PathLike, *, gamma: float | None = None) -> Path:
    """Write `image` ((H, W, 3) float in [0, 1], or uint8) as an 8-bit RGB PNG at `path`.

    Atomic: the file is written beside `path` under a temporary name and renamed into place,
    so a failure leaves neither a partial file nor a stray temporary. `gamma`, if given,
    encodes ``I ** (1 / gamma)`` before quantising; none is applied by default.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidTypeError(f"path: expected a file path, got {type(path).__name__}")
    path = Path(path)
    pixels = to_uint8(image)  # validates before anything else
    if gamma is not None:
        gamma = _v.real("gamma", gamma, low=0, low_open=True)
        pixels = to_uint8((pixels / 255.0) ** (1.0 / gamma))
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SceneFileNotFoundError(f"{path}: cannot write the PNG, folder {str(folder)!r} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(encode_png(pixels))
        os.chmod(tmp, _new_file_mode(path))  # mkstemp makes 0600; a PNG is an ordinary file
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise GlphongError(f"{path}: cannot write the PNG: {exc.strerror or exc}") from exc
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _new_file_mode(path: Path) -> int:
    """The mode an ordinary new file gets here (0666 less the umask), or the existing file's."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return 0o666 & ~_umask()


@contextmanager
def staged_folder(folder: Union[str, Path]) -> Iterator[Path]:
    """Write a set of files all or nothing: yields a new temporary folder beside `folder` to
    write them into. When the block ends without an error they move into `folder` (made, with
    its parents, if missing); else the temporary folder is deleted, and so are the parents
    made for it, so nothing new is left behind."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise GlphongError(f"{folder}: expected a folder, got a file")
    parent = folder.parent
    made = [p for p in (parent, *parent.parents) if not p.exists()]  # deepest first
    parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp", dir=parent))
    try:
        yield stage
        if folder.is_dir():
            for src in sorted(p for p in stage.rglob("*") if not p.is_dir()):
                target = folder / src.relative_to(stage)
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, target)
        else:
            os.chmod(stage, 0o777 & ~_umask())  # mkdtemp makes 0700; the folder is an ordinary one
            os.rename(stage, folder)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        for p in made:
            try:
                p.rmdir()
            except OSError:
                break
        raise
    shutil.rmtree(stage, ignore_errors=True)  # what is left of it once its files moved




# -- scenes ---------------------------------------------------------------------------------------

def load_objects(path: PathLike) -> Tuple[Tuple[Object, ...], Optional["FileCamera"]]:
    """The objects of a mesh file, and its camera where it holds one (glTF): a glTF or GLB
    file's node tree (`glphong.readers.gltf`), an OBJ's material groups with their MTL
    (`glphong.readers.obj`), one object for PLY, STL and OFF (two-sided: CONVENTIONS 9).
    A mesh placed by several nodes is one `Mesh` in several Objects. Errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise SceneFileNotFoundError(f"{path}: no such file")
    suffix = path.suffix.lower()
    try:
        import trimesh
        loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises many types for a corrupt file
        raise SceneFileError(f"{path}: cannot read the mesh ({type(exc).__name__}: {exc})") from None
    parts = loaded.geometry.values() if hasattr(loaded, "graph") else [loaded]  # type: ignore[attr-defined]
    if not any(len(faces) > 0 for faces in (getattr(part, "faces", None) for part in parts)
               if faces is not None):
        raise SceneFileError(f"{path}: holds no triangles")
    camera = None
    try:
        if suffix in (".gltf", ".glb"):
            from .readers.gltf import GltfError, read_gltf
            try:
                contents = read_gltf(path, loaded)
            except GltfError as exc:
                raise SceneFileError(f"{path}: {exc}") from None
            objects, camera = contents.objects, contents.camera
        elif suffix == ".obj":
            from .readers.obj import read_obj
            objects = read_obj(path, loaded)
        else:
            objects = from_trimesh_scene(loaded)
    except (SceneFileError, SceneFileNotFoundError):
        raise
    except GlphongError as exc:
        raise SceneFileError(f"{path}: {exc}") from None
    return objects, camera


def load_mesh(path: PathLike) -> Mesh:
    """A `Mesh` from a mesh file of one object, with its vertex colours and uv where the file
    has them; a glTF node's transform is applied to the vertices. A file of several objects
    is an error: `load_objects` (or `glphong.load_scene`) gives them."""
    path = Path(path)
    objects, _ = load_objects(path)
    if len(objects) != 1:
        raise SceneFileError(f"{path}: holds {len(objects)} objects, expected one mesh; "
                             f"glphong.load_scene reads them all")
    obj = objects[0]
    mesh = obj.mesh
    m = obj.transform
    if np.array_equal(m, np.eye(4)):  # type: ignore[arg-type]
        return mesh
    normals = mesh.normals @ obj.normal_matrix.T
    return Mesh(mesh.vertices @ m[:3, :3].T + m[:3, 3], mesh.faces, colors=mesh.colors,  # type: ignore[index]
                normals=normals, uv=mesh.uv)


def from_trimesh_scene(tm_scene) -> Tuple[Object, ...]:
    """The `Object`s of a ``trimesh.Scene`` (or one ``trimesh.Trimesh``): one per node
    placing a triangle geometry, with its world transform and name; shared geometry stays one
    `Mesh`. See `glphong.readers.meshes.from_trimesh_scene`."""
    from .readers.meshes import from_trimesh_scene as convert

    return convert(tm_scene)


def mesh_file_scene(path: PathLike, width: int = 512, height: int = 512) -> Scene:
    """The `Scene` of a mesh file (`load_objects`): seen from its own camera where it holds
    one, else framed by `default_camera` around all its objects; lit by the camera-fixed rig
    `glphong.scene.default_lights` (it stays in front as the camera moves). A file of one
    untransformed mesh gives a one-mesh scene (its material is `scene.material`)."""
    objects, file_camera = load_objects(path)
    one = objects[0] if len(objects) == 1 else None
    if one is not None and np.array_equal(np.asarray(one.transform), np.eye(4)):
        scene = framed_scene(one.mesh, width, height, lights=camera_lights(), material=one.material)
    else:
        scene = framed_scene(objects, width, height, lights=camera_lights())
    if file_camera is not None:
        try:
            scene = replace(scene, camera=file_camera.camera(width, height, scene.bounding_sphere()[0]))
        except GlphongError as exc:
            raise SceneFileError(f"{path}: camera {file_camera.name or ''}: {exc}") from None
    return scene


def default_camera(mesh: Union[Mesh, Scene], width: int = 512, height: int = 512,
                   fov_y: float = 35.0) -> Camera:
    """A camera that frames the bounding sphere of a mesh, or of a scene's objects (world
    space), from the front (+z), a little above."""
    centre, radius = mesh.bounding_sphere()
    radius = max(radius, 1e-6)
    half = math.radians(min(fov_y, fov_y * width / height) / 2)
    distance = radius / math.sin(half) * 1.05
    direction = np.array([0.35, 0.45, 1.0])
    direction /= np.linalg.norm(direction)
    return Camera(centre + direction * distance, centre, (0, 1, 0), fov_y=fov_y, width=width,
                  height=height)


def default_lights(mesh: Union[Mesh, Scene]) -> tuple:
    """World point lights around a mesh's or a scene's bounding sphere (what scene files
    without [[lights]] get): a key light above right, a dimmer fill from the left, a rim
    light behind. Mesh files get the camera-fixed `glphong.scene.default_lights` instead."""
    centre, radius = mesh.bounding_sphere()
    radius = max(radius, 1e-6)
    return (PointLight(centre + radius * np.array([2.5, 3.0, 3.5]), (0.85, 0.85, 0.8)),
            PointLight(centre + radius * np.array([-3.5, 1.0, 2.0]), (0.3, 0.32, 0.4)),
            PointLight(centre + radius * np.array([0.0, 2.0, -4.0]), (0.25, 0.25, 0.25)))


def framed_scene(mesh, width: int = 512, height: int = 512, *, lights=None,
                 material: Optional[Material] = None) -> Scene:
    """`mesh` (a `Mesh`, a sequence of `Object`s, or a ``trimesh.Trimesh`` or
    ``trimesh.Scene``) with `default_camera` framing all of it, `lights` (default: the world
    rig `default_lights` of its bounds) and `material` (default `Material()`; a bare Mesh's)."""
    if not isinstance(mesh, (Mesh, Object, list, tuple)) and (hasattr(mesh, "graph") or
                                                              hasattr(mesh, "faces")):
        mesh = from_trimesh_scene(mesh)
    probe = Scene(mesh, _PROBE_CAMERA, (), material)
    return Scene(probe.objects, default_camera(probe, width, height),
                 default_lights(probe) if lights is None else lights, probe.material,
                 ambient=(0.2, 0.2, 0.2), background=(0.0, 0.0, 0.0))


#: Stands in for the camera while the bounds of a scene to be framed are taken.
_PROBE_CAMERA = Camera((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


COURSE_KEYS = ("verts", "vertex_colors", "face_indices", "cam_eye", "cam_up", "cam_lookat",
               "ka", "kd", "ks", "n", "light_positions", "light_intensities", "Ia", "M", "N",
               "W", "H", "bg_color", "focal")


def read_course_dict(path: PathLike) -> dict:
    """The dict saved in a course ``.npy`` file, with every key of CONVENTIONS 7 present."""
    path = Path(path)
    if not path.is_file():
        raise SceneFileNotFoundError(f"{path}: no such file")
    try:
        raw = np.load(path, allow_pickle=True)
        data = raw.item() if isinstance(raw, np.ndarray) and raw.dtype == object and raw.shape == () else raw
    except Exception as exc:
        raise SceneFileError(f"{path}: not a readable .npy file ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise SceneFileError(f"{path}: expected a course scene (a dict saved with np.save), got "
                             f"{type(data).__name__}")
    missing = [k for k in COURSE_KEYS if k not in data]
    if missing:
        raise SceneFileError(f"{path}: missing key(s) {', '.join(missing)} of a course scene")
    return data


#: The scene model's argument names and the course file's keys (CONVENTIONS 7) they come
#: from, so that errors name the file's keys (ka, kd, ks and the course's own checks do already).
COURSE_NAMES = {"vertices": "verts", "faces": "face_indices", "colors": "vertex_colors",
                "eye": "cam_eye", "target": "cam_lookat", "up": "cam_up", "width": "N",
                "height": "M", "sensor_width": "W", "sensor_height": "H", "fov_y": "focal, H",
                "fov_x": "focal, W", "shininess": "n", "light position": "light_positions",
                "light intensity": "light_intensities", "ambient": "Ia", "background": "bg_color"}


def course_scene(data: dict) -> Scene:
    """A main-API `Scene` from a course scene dict (CONVENTIONS 7): verts 3 x Nv, faces 3 x Nt,
    lights one a row, pinhole camera from focal, W, H over an N x M image; uint8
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
    colors = None if data["vertex_colors"] is None else rows(
        "vertex_colors", f"(3, {len(verts)}) like verts", len(verts)).T
    positions = np.atleast_2d(numbers("light_positions", "(L, 3)").astype(float))
    intensities = np.atleast_2d(numbers("light_intensities", "(L, 3)").astype(float))
    if positions.shape[-1] != 3 or intensities.shape != positions.shape:
        raise InvalidValueError(f"light_positions, light_intensities: expected two arrays of shape "
                                f"(L, 3), got {positions.shape} and {intensities.shape}")
    mesh = Mesh(verts, faces, colors=colors)
    camera = Camera.pinhole(_flat3("cam_eye", data), _flat3("cam_lookat", data), _flat3("cam_up", data),
                            _scalar("focal", data), _scalar("W", data), _scalar("H", data),
                            width=_int("N", data), height=_int("M", data))
    lights = tuple(PointLight(p, i) for p, i in zip(positions, intensities))
    material = Material(ka=_scalar("ka", data), kd=_scalar("kd", data), ks=_scalar("ks", data),
                        shininess=_scalar("n", data))
    return Scene(mesh, camera, lights, material, ambient=_flat3("Ia", data),
                 background=_flat3("bg_color", data))


def course_dict(scene: Scene, focal: float = 70.0) -> dict:
    """`scene` as a course scene dict (CONVENTIONS 7), the inverse of `course_scene`: verts,
    vertex_colors (the scene's surface colours) 3 x Nv, face_indices 3 x Nt, lights one a
    row, and a pinhole of focal length `focal` (the course's 70 by default) whose W x H sensor
    gives the camera's fields of view over its N x M image. The layout has no place for the
    camera's clip distances, given vertex normals or the material's colour (where the mesh has
    no colours, that colour is in vertex_colors)."""
    focal = _v.real("focal", focal, low=0, low_open=True)
    cam, mat, mesh = scene.camera, scene.material, scene.mesh
    for i, light in enumerate(scene.world_lights()):
        if not isinstance(light, PointLight) or not np.array_equal(light.attenuation, [1.0, 0.0, 0.0]):
            raise InvalidValueError(f"lights[{i}]: the course layout holds point lights without "
                                    f"attenuation, got {scene.lights[i]!r}")
    scene = replace(scene, lights=scene.world_lights())  # camera-fixed lights placed for this camera
    sensor_h = 2 * focal * math.tan(math.radians(cam.fov_y) / 2)
    sensor_w = (sensor_h * cam.aspect if cam.fov_x is None
                else 2 * focal * math.tan(math.radians(cam.fov_x) / 2))
    return {"verts": mesh.vertices.T.copy(), "vertex_colors": np.array(scene.surface_colors()).T,
            "face_indices": mesh.faces.T.copy(), "cam_eye": cam.eye.copy(),
            "cam_up": cam.up.copy(), "cam_lookat": cam.target.copy(), "ka": mat.ka,
            "kd": mat.kd, "ks": mat.ks, "n": mat.shininess,
            "light_positions": np.array([l.position for l in scene.lights]).reshape(-1, 3),
            "light_intensities": np.array([l.intensity for l in scene.lights]).reshape(-1, 3),
            "Ia": scene.ambient.copy(), "M": cam.height, "N": cam.width, "W": sensor_w,
            "H": sensor_h, "bg_color": scene.background.copy(), "focal": focal}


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
