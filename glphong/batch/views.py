"""Views of a batch: where the camera stands for each frame, and the cameras written down.

A `View` is either a direction from the model (framed per model: the camera looks at the
centre of the model's bounding sphere from far enough away that the sphere fills the field
of view) or an explicit eye/target/up in world units (the same for every model). `orbit` and
`random_views` make direction views; `load_views` reads explicit ones from JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import validate as _v
from ..bounds import framing_distance
from ..errors import InvalidTypeError, InvalidValueError, SceneFileError, SceneFileNotFoundError
from ..scene import Camera, Mesh, Scene

#: The vertical field of view of a batch camera where neither the view nor the caller gives one
#: (the field of view `glphong render` frames a mesh file with).
DEFAULT_FOV = 35.0
_Y_UP = (0.0, 1.0, 0.0)


@dataclass(frozen=True)
class View:
    """One camera placement. Either `direction` (a unit vector from the model's centre towards
    the eye; the distance comes from the model's bounding sphere) or `eye` and `target` (world
    coordinates, used as given; without `target` the camera looks at the centre of the model's
    bounding sphere). `up`: the camera's up direction. `fov`: vertical field of view in
    degrees, or None for the batch's."""

    direction: tuple[float, float, float] | None = None
    eye: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    up: tuple[float, float, float] = _Y_UP
    fov: float | None = None

    def camera(self, mesh: Mesh | Scene, width: int, height: int, fov: float = DEFAULT_FOV) -> Camera:
        """The `Camera` of this view for `mesh` (or all of a scene's objects, in world space) at
        width x height pixels; `fov` (degrees) where the view has none. Clip distances follow
        the scene (docs/conventions.md section 4)."""
        fov_y = self.fov if self.fov is not None else fov
        centre, radius = mesh.bounding_sphere()
        if self.direction is None:
            assert self.eye is not None  # an explicit view
            target = self.target if self.target is not None else tuple(centre.tolist())
            try:
                return Camera(self.eye, target, self.up, fov_y=fov_y, width=width, height=height)
            except InvalidValueError as exc:
                raise InvalidValueError(
                    f"views: the view from eye {list(self.eye)} without target (the model's centre "
                    f"{list(target)}): {exc}"
                ) from None
        distance = framing_distance(radius, fov_y, width, height)
        eye = centre + np.asarray(self.direction) * distance
        return Camera(
            tuple(eye.tolist()), tuple(centre.tolist()), self.up, fov_y=fov_y, width=width, height=height
        )


def _up_for(direction: np.ndarray) -> tuple[float, float, float]:
    # y up, except looking straight down or up, where y is the view direction itself.
    return _Y_UP if abs(direction[1]) < 0.9999 else (0.0, 0.0, -1.0 if direction[1] > 0 else 1.0)


def _direction_view(d: np.ndarray) -> View:
    d = d / np.linalg.norm(d)
    return View(direction=(float(d[0]), float(d[1]), float(d[2])), up=_up_for(d))


def orbit(n: int, elevation: float = 20.0) -> list[View]:
    """`n` views evenly spaced in azimuth around the y axis at `elevation` degrees above the
    horizontal plane, the first from +z (the front), turning towards +x."""
    n = _v.integer("n", n, low=1)
    elevation = _v.real("elevation", elevation, low=-90, high=90, low_open=True, high_open=True)
    el = math.radians(elevation)
    views = []
    for k in range(n):
        az = 2 * math.pi * k / n
        views.append(
            _direction_view(
                np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
            )
        )
    return views


def random_views(n: int, seed: int = 0, hemisphere: bool = False) -> list[View]:
    """`n` view directions uniform on the sphere (or on its upper half, y >= 0), the same for
    the same `seed` on any machine: z = 1 - 2u and an azimuth 2 pi v from NumPy's PCG64 doubles
    (the area of a sphere's zone is proportional to its height, so this is uniform)."""
    n = _v.integer("n", n, low=1)
    seed = _v.integer("seed", seed, low=0)
    uv = np.random.Generator(np.random.PCG64(seed)).random((n, 2))
    y = 1.0 - 2.0 * uv[:, 0]
    if hemisphere:
        y = np.abs(y)
    ring = np.sqrt(np.maximum(0.0, 1.0 - y * y))
    phi = 2 * math.pi * uv[:, 1]
    return [
        _direction_view(np.array([r * math.sin(p), yy, r * math.cos(p)])) for r, p, yy in zip(ring, phi, y)
    ]


def load_views(source: str | Path | Sequence[dict]) -> list[View]:
    """Explicit views from a JSON file (or the list it holds): a list of objects with `eye`
    (3 numbers, world units), and optionally `target` (default: the centre of each model's
    bounding sphere), `up` (default 0,1,0) and `fov` (vertical, degrees). Errors name the
    file and the entry."""
    where = "views"
    if isinstance(source, (str, Path)):
        path = Path(source)
        where = str(path)
        if not path.is_file():
            raise SceneFileNotFoundError(f"{path}: no such views file")
        try:
            data = json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise SceneFileError(f"{path}: not a JSON file ({exc})") from None
    else:
        data = source
    if not isinstance(data, list) or not data:
        raise InvalidValueError(
            f"{where}: expected a non-empty JSON list of views "
            f'({{"eye": [x, y, z], "target": [x, y, z]}}), got {type(data).__name__}'
        )
    views = []
    for i, entry in enumerate(data):
        name = f"{where}[{i}]"
        if not isinstance(entry, dict):
            raise InvalidTypeError(
                f"{name}: expected an object with eye (and target, up, fov), got {type(entry).__name__}"
            )
        unknown = sorted(set(entry) - {"eye", "target", "up", "fov"})
        if unknown:
            raise InvalidValueError(
                f"{name}: unknown key(s) {', '.join(unknown)}; expected eye, target, up, fov"
            )
        if "eye" not in entry:
            raise InvalidValueError(f"{name}: missing 'eye' (3 numbers)")
        eye = tuple(_v.vec3(f"{name}.eye", entry["eye"]).tolist())
        target = (
            None
            if entry.get("target") is None
            else tuple(_v.vec3(f"{name}.target", entry["target"]).tolist())
        )
        up = tuple(_v.vec3(f"{name}.up", entry.get("up", _Y_UP)).tolist())
        fov = (
            None
            if entry.get("fov") is None
            else _v.real(f"{name}.fov", entry["fov"], low=0, high=180, low_open=True, high_open=True)
        )
        if target is not None:
            try:  # the camera's own checks (eye != target, up not along the view), named
                Camera(eye, target, up, fov_y=fov or DEFAULT_FOV)
            except InvalidValueError as exc:
                raise InvalidValueError(f"{name}: {exc}") from None
        views.append(View(eye=eye, target=target, up=up, fov=fov))
    return views


# -- cameras written down (docs/conventions.md section 12) -------------------------------------


def intrinsics(camera: Camera) -> dict[str, float]:
    """w, h, fl_x, fl_y, cx, cy (pixels) and camera_angle_x/y (radians) of `camera`: a pixel
    at column u, row v (from the top left corner, pixel centres at +0.5) sees the camera-space
    direction ((u - cx) / fl_x, -(v - cy) / fl_y, -1) (docs/conventions.md sections 4 and 12)."""
    w, h = camera.width, camera.height
    half_y = math.radians(camera.fov_y) / 2
    half_x = math.atan(math.tan(half_y) * w / h) if camera.fov_x is None else math.radians(camera.fov_x) / 2
    return {
        "w": w,
        "h": h,
        "fl_x": w / 2 / math.tan(half_x),
        "fl_y": h / 2 / math.tan(half_y),
        "cx": w / 2,
        "cy": h / 2,
        "camera_angle_x": 2 * half_x,
        "camera_angle_y": 2 * half_y,
    }


def camera_to_world(camera: Camera) -> np.ndarray:
    """4 x 4 camera-to-world matrix in OpenGL axes (x right, y up, looking along -z)."""
    return np.linalg.inv(camera.view_matrix())


def transforms(cameras: Sequence[Camera], file_paths: Sequence[str]) -> dict:
    """The transforms.json document (nerfstudio / instant-ngp layout, docs/conventions.md section 12) of
    `cameras`, frame k stored at `file_paths[k]` (relative to the file). The intrinsics of the
    first camera are at the top; a frame whose intrinsics differ carries its own."""
    if not cameras:
        raise InvalidValueError("cameras: expected at least one camera, got none")
    top = intrinsics(cameras[0])
    doc: dict = dict(top)
    frames = []
    for cam, path in zip(cameras, file_paths):
        frame: dict = {"file_path": path}
        own = intrinsics(cam)
        if own != top:
            frame.update(own)
        frame["transform_matrix"] = camera_to_world(cam).tolist()
        frames.append(frame)
    doc["frames"] = frames
    return doc
