"""Reading scenes (mesh files, course ``.npy`` scenes) and writing PNG images; the writers and
readers of depth, normal and id maps live in `glphong.channels` and are re-exported here."""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import BinaryIO, Union

import numpy as np

from . import validate as _v
from .channels import (colorize, colorize_ids, load_depth, load_ids, load_normals,  # noqa: F401
                       save_depth, save_frame, save_ids, save_normals)
from .errors import (GlphongError, InvalidTypeError, InvalidValueError, SceneFileError,
                     SceneFileNotFoundError)
from .scene import Camera, Material, Mesh, PointLight, Scene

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


def save_png(image: np.ndarray, path: PathLike, *, gamma: float | None = None,
             alpha: np.ndarray | None = None, premultiplied: bool = False) -> Path:
    """Write `image` ((H, W, 3) float in [0, 1], or uint8) as an 8-bit RGB PNG at `path`;
    an (H, W, 4) image, or one given `alpha` ((H, W) in [0, 1]), as an RGBA PNG
    (`glphong.channels.rgba_pixels`: straight alpha; `premultiplied` colour is divided back).

    Atomic: the file is written beside `path` under a temporary name and renamed into place,
    so a failure leaves neither a partial file nor a stray temporary. `gamma`, if given,
    encodes ``I ** (1 / gamma)`` before quantising; none is applied by default.
    """
    shape: tuple = getattr(image, "shape", ())
    if alpha is not None or (len(shape) == 3 and shape[2] == 4):
        from .channels import save_rgba
        return save_rgba(image, path, alpha=alpha, premultiplied=premultiplied, gamma=gamma)
    pixels = to_uint8(image)  # validates before anything else
    if gamma is not None:
        gamma = _v.real("gamma", gamma, low=0, low_open=True)
        pixels = to_uint8((pixels / 255.0) ** (1.0 / gamma))

    def write(fh: BinaryIO) -> None:
        fh.write(encode_png(pixels))

    return write_file(path, write, what="PNG")


def write_file(path: PathLike, data: bytes | Callable[[BinaryIO], None], *,
               what: str = "file", name: str = "path") -> Path:
    """Write `data` (bytes, or ``data(file)`` that writes them) to `path` atomically: beside
    it under a temporary name, then renamed into place, so a failure leaves neither a partial
    file nor a stray temporary. OS errors become a `GlphongError` naming `path` and `what`."""
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidTypeError(f"{name}: expected a file path, got {type(path).__name__}")
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SceneFileNotFoundError(f"{path}: cannot write the {what}, folder {str(folder)!r} "
                                     f"does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data)
        os.chmod(tmp, _new_file_mode(path))  # mkstemp makes 0600; an image is an ordinary file
        os.replace(tmp, path)
    except BaseException as exc:
        with suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise GlphongError(f"{path}: cannot write the {what}: {exc.strerror or exc}") from exc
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

def load_scene(path: PathLike) -> Scene:
    """Read a scene: a mesh file trimesh reads (OBJ, PLY, STL, OFF, GLB), framed from its
    bounding sphere with a default light rig; a course ``.npy`` scene (CONVENTIONS 7); or a
    ``.toml`` scene file. Errors name the file and what is wrong."""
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
        return framed_scene(load_mesh(path))
    raise SceneFileError(f"{path}: unknown file type {suffix or '(none)'!r}; expected one of "
                         f".npy, .toml, {', '.join(MESH_SUFFIXES)}")


def load_mesh(path: PathLike) -> Mesh:
    """A `Mesh` from a mesh file, with its vertex colours where the file has them."""
    path = Path(path)
    if not path.is_file():
        raise SceneFileNotFoundError(f"{path}: no such file")
    try:
        import trimesh
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for a corrupt file
        raise SceneFileError(f"{path}: cannot read the mesh ({type(exc).__name__}: {exc})") from None
    faces = getattr(loaded, "faces", None)
    vertices = getattr(loaded, "vertices", None)
    if faces is None or vertices is None or len(faces) == 0 or len(vertices) == 0:
        raise SceneFileError(f"{path}: holds no triangles")
    colors = None
    visual = getattr(loaded, "visual", None)
    if visual is not None and getattr(visual, "kind", None) == "vertex":
        vc = np.asarray(visual.vertex_colors, dtype=np.uint8)  # RGBA: Mesh drops the alpha
        if vc.shape[0] == len(vertices):
            colors = vc
    try:
        return Mesh(np.asarray(vertices), np.asarray(faces), colors=colors)
    except GlphongError as exc:
        raise SceneFileError(f"{path}: {exc}") from None


def default_camera(mesh: Mesh, width: int = 512, height: int = 512, fov_y: float = 35.0) -> Camera:
    """A camera that frames the mesh's bounding sphere from the front (+z), a little above."""
    centre, radius = mesh.bounding_sphere()
    radius = max(radius, 1e-6)
    half = math.radians(min(fov_y, fov_y * width / height) / 2)
    distance = radius / math.sin(half) * 1.05
    direction = np.array([0.35, 0.45, 1.0])
    direction /= np.linalg.norm(direction)
    return Camera(centre + direction * distance, centre, (0, 1, 0), fov_y=fov_y, width=width,
                  height=height)


def default_lights(mesh: Mesh) -> tuple:
    """A key light above right of the camera, a dimmer fill from the left, a rim light behind."""
    centre, radius = mesh.bounding_sphere()
    radius = max(radius, 1e-6)
    return (PointLight(centre + radius * np.array([2.5, 3.0, 3.5]), (0.85, 0.85, 0.8)),
            PointLight(centre + radius * np.array([-3.5, 1.0, 2.0]), (0.3, 0.32, 0.4)),
            PointLight(centre + radius * np.array([0.0, 2.0, -4.0]), (0.25, 0.25, 0.25)))


def framed_scene(mesh: Mesh, width: int = 512, height: int = 512) -> Scene:
    """`mesh` with `default_camera`, `default_lights` and the default material."""
    return Scene(mesh, default_camera(mesh, width, height), default_lights(mesh), Material(),
                 ambient=(0.2, 0.2, 0.2), background=(0.0, 0.0, 0.0))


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
