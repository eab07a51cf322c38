"""The scene model: Mesh, Texture, Material, Object, Camera, PointLight, DirectionalLight, Scene.

Plain, immutable data, validated once when built (docs/conventions.md sections 3, 4, 9, 10). Both
renderers read these and nothing else. Use ``dataclasses.replace(obj, field=...)`` for a changed copy.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Callable, ClassVar, Union

import numpy as np

from . import validate as _v
from .errors import InvalidTypeError, InvalidValueError, describe
from .face_colors import split_face_colors
from .normals import split_sharp_edges, vertex_normals
from .transforms import look_at, orthographic, perspective

#: The largest image side the scene model accepts (a sanity bound, as large as any GL driver
#: allows today); each GPU backend checks its own context's limits (docs/conventions.md section 8).
MAX_IMAGE_SIDE = 32768
#: The largest entry a transform may have: the float32 range the renderers draw in (a larger
#: one cannot be drawn, and its determinant may overflow float64).
MAX_TRANSFORM_ENTRY = float(np.finfo(np.float32).max)

#: A 3-vector field: given as any sequence of 3 numbers (or an array), stored as a read-only
#: float64 array of shape (3,).
Vec3 = Union[Sequence[float], np.ndarray]


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr)
    arr.flags.writeable = False
    return arr


class Mesh:
    """A triangle mesh.

    vertices: (V, 3) world positions. faces: (F, 3) vertex indices, counter-clockwise seen
    from outside. colors: optional (V, 3) RGB in [0, 1] (uint8 is read as 0..255). normals:
    optional (V, 3) vertex normals; computed with `vertex_normals` (lazily, cached) when absent.
    uv: optional (V, 2) texture coordinates, origin at the texture's bottom-left corner, v up
    (docs/conventions.md section 10). crease_angle: optional, degrees in [0, 180]: where faces meet
    at more than this angle the vertex is split (`glphong.normals.split_sharp_edges`), so the Mesh holds more
    vertices, its faces re-indexed, colours and uv carried along, and the edge shades hard; None
    (the default) keeps one smooth normal a vertex (docs/conventions.md section 3). Not with `normals`.
    The arrays are copied and made read-only, so a Mesh never changes after it is built.
    Vertices are in the mesh's own space; an `Object` places it in the world.
    """

    __slots__ = ("vertices", "faces", "colors", "uv", "crease_angle", "_normals", "_bounds", "__weakref__")

    def __init__(self, vertices, faces, colors=None, normals=None, uv=None, crease_angle=None):
        verts = _v.as_array("vertices", vertices, (-1, 3))
        if len(verts) == 0:
            raise InvalidValueError("vertices: expected at least one vertex, got an empty array")
        faces = _faces("faces", faces, len(verts))
        if colors is not None:
            colors = _colors("colors", colors, len(verts))
        if normals is not None:
            normals = _v.as_array("normals", normals, (len(verts), 3))
            length = np.linalg.norm(normals, axis=1)
            normals = np.where(
                length[:, None] > 0, normals / np.maximum(length, 1e-300)[:, None], np.array([0.0, 0.0, 1.0])
            )
        if uv is not None:
            uv = _v.as_array("uv", uv, (len(verts), 2))
        if crease_angle is not None:
            if normals is not None:
                raise InvalidValueError(
                    "crease_angle: expected None when normals are given (the "
                    f"normals decide the shading), got {crease_angle!r}"
                )
            crease_angle = _v.real("crease_angle", crease_angle, low=0, high=180)
            faces, source, normals = split_sharp_edges(verts, faces, crease_angle)
            verts = verts[source]
            colors = None if colors is None else colors[source]
            uv = None if uv is None else uv[source]
        self.crease_angle = crease_angle
        self.vertices = _frozen(verts)
        self.faces = _frozen(faces)
        self.colors = None if colors is None else _frozen(colors)
        self.uv = None if uv is None else _frozen(uv)
        self._normals = None if normals is None else _frozen(normals)
        self._bounds = None

    @classmethod
    def from_trimesh(cls, mesh, crease_angle: float | None = None) -> Mesh:
        """A Mesh of a ``trimesh.Trimesh``: its vertices and faces as they are, its vertex
        colours where it has them (`visual.kind == "vertex"`); face colours (`visual.kind ==
        "face"`) become the colours of their corners, a vertex split where its faces differ
        (`glphong.face_colors.split_face_colors`)."""
        vertices, faces = getattr(mesh, "vertices", None), getattr(mesh, "faces", None)
        if vertices is None or faces is None:
            raise InvalidTypeError(f"mesh: expected a trimesh.Trimesh, got {describe(mesh)}")
        vertices, faces = np.asarray(vertices), np.asarray(faces)
        colors = None
        visual = getattr(mesh, "visual", None)
        kind = getattr(visual, "kind", None) if visual is not None else None
        if kind == "vertex":
            colors = np.asarray(visual.vertex_colors, dtype=np.uint8)  # type: ignore[union-attr]
        elif kind == "face" and len(faces) > 0:
            per_face = np.asarray(visual.face_colors, dtype=np.uint8)[:, :3]  # type: ignore[union-attr]
            source, faces, colors = split_face_colors(faces, per_face)
            vertices = vertices[source]
        return cls(vertices, faces, colors=colors, crease_angle=crease_angle)

    @property
    def normals(self) -> np.ndarray:
        """(V, 3) unit vertex normals (given, or area-weighted from the faces)."""
        if self._normals is None:
            self._normals = _frozen(vertex_normals(self.vertices, self.faces))
        return self._normals

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3): the minimum and maximum corner of the axis-aligned bounding box."""
        if self._bounds is None:
            self._bounds = _frozen(np.stack([self.vertices.min(0), self.vertices.max(0)]))
        return self._bounds

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre, radius) of a sphere around the box: cheap and always encloses the mesh."""
        lo, hi = self.bounds
        centre = (lo + hi) / 2
        return centre, float(np.linalg.norm(hi - lo) / 2)

    def __repr__(self) -> str:
        crease = "" if self.crease_angle is None else f", crease_angle={self.crease_angle:g}"
        return (
            f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces, "
            f"colors={'yes' if self.colors is not None else 'no'}, "
            f"uv={'yes' if self.uv is not None else 'no'}{crease})"
        )


def _is_trimesh(value) -> bool:
    return type(value).__name__ == "Trimesh" and type(value).__module__.startswith("trimesh")


#: The `Object`s of a ``trimesh.Scene``: `glphong.readers.meshes.from_trimesh_scene`, attached by
#: the package's entry (glphong/__init__.py) so that the scene model imports no file reader.
trimesh_scene_objects: Callable[[Any], tuple[Object, ...]] | None = None


def _is_trimesh_scene(value) -> bool:
    return type(value).__name__ == "Scene" and type(value).__module__.startswith("trimesh")


def as_mesh(mesh, name: str = "mesh") -> Mesh:
    """`mesh` if it is a `Mesh`; a ``trimesh.Trimesh`` made into one (`Mesh.from_trimesh`)."""
    if isinstance(mesh, Mesh):
        return mesh
    if _is_trimesh(mesh):
        return Mesh.from_trimesh(mesh)
    raise InvalidTypeError(f"{name}: expected a glphong.Mesh or a trimesh.Trimesh, got {describe(mesh)}")


def _faces(name: str, faces, n_vertices: int) -> np.ndarray:
    arr = _v.numeric(name, faces, "integer vertex indices of shape (F, 3)")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidValueError(f"{name}: expected shape (F, 3), got shape {tuple(arr.shape)}")
    if len(arr) == 0:
        raise InvalidValueError(f"{name}: expected at least one triangle, got an empty array")
    if not np.issubdtype(arr.dtype, np.integer) and (
        not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr))
    ):
        raise InvalidValueError(
            f"{name}: expected whole-number vertex indices, got non-integer "
            f"values such as {arr[arr != np.round(arr)][:1].tolist() or 'NaN'}"
        )
    lo, hi = arr.min(), arr.max()
    if lo < 0 or hi >= n_vertices:
        raise InvalidValueError(
            f"{name}: expected indices in [0, {n_vertices - 1}] for {n_vertices} "
            f"vertices, got indices from {lo:g} to {hi:g}"
        )
    return arr.astype(np.int64)


def _colors(name: str, colors, n_vertices: int) -> np.ndarray:
    raw = (
        _v.to_numpy(name, colors, f"an array of shape ({n_vertices}, 3)")
        if not isinstance(colors, (str, bytes))
        else colors
    )
    if isinstance(raw, np.ndarray) and raw.ndim == 2 and raw.shape[1] == 4:
        raw = raw[:, :3]  # RGBA from a mesh file: alpha is not used
    arr = _v.as_array(name, raw, (n_vertices, 3))
    if isinstance(raw, np.ndarray) and raw.dtype == np.uint8:
        arr = arr / 255.0
    if np.any((arr < 0) | (arr > 1)):
        raise InvalidValueError(
            f"{name}: expected RGB values in [0, 1], got values from {arr.min():g} to {arr.max():g}"
        )
    return arr


class _ValueEquality:
    """== and hash by value for the frozen dataclasses below, whose fields hold NumPy arrays
    (the generated ones would ask an array for its truth value). A Mesh compares by identity."""

    __dataclass_fields__: ClassVar[dict[str, Any]]  # set by @dataclass on each subclass

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    def __hash__(self):
        return hash(tuple(_key(getattr(self, f.name)) for f in fields(self)))


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b)
    return a == b


def _key(value):
    return tuple(value.ravel().tolist()) if isinstance(value, np.ndarray) else value


PROJECTIONS = ("perspective", "orthographic")


@dataclass(frozen=True, eq=False)
class Camera(_ValueEquality):
    """A look-at camera (OpenGL / gluLookAt conventions, docs/conventions.md section 4).

    eye, target, up: world 3-vectors; fov_y: vertical field of view in degrees, in (0, 180);
    width, height: image size in pixels. fov_x: horizontal field of view in degrees, derived
    from fov_y and the aspect ratio when None (set by `Camera.pinhole`). near, far: clip
    distances, derived from the scene's bounds when None. projection: "perspective" (default)
    or "orthographic"; an orthographic camera needs `height_world`, the full height of the
    view in world units (the width follows the aspect), and ignores the fields of view.
    window: None (the default), or (x0, y0, full_width, full_height) in pixels: this camera's
    width x height picture is then the part of a full_width x full_height picture (the same
    camera at that size) that starts at column x0, row y0 (row 0 on top), pixel for pixel.
    Drawing a picture in such tiles is how frames larger than a framebuffer are made.
    """

    eye: Vec3
    target: Vec3
    up: Vec3 = (0.0, 1.0, 0.0)
    fov_y: float = 45.0
    width: int = 512
    height: int = 512
    fov_x: float | None = None
    near: float | None = None
    far: float | None = None
    projection: str = "perspective"
    height_world: float | None = None
    window: tuple[int, int, int, int] | None = None

    def __post_init__(self):
        eye = _v.vec3("eye", self.eye)
        target = _v.vec3("target", self.target)
        up = _v.vec3("up", self.up)
        forward = target - eye
        dist = float(np.linalg.norm(forward))
        if dist <= 1e-12 * max(1.0, float(np.abs(eye).max())):
            raise InvalidValueError(f"eye, target: expected two different points, got both at {eye.tolist()}")
        if np.linalg.norm(up) == 0:
            raise InvalidValueError("up: expected a non-zero vector, got (0, 0, 0)")
        sin = np.linalg.norm(np.cross(forward / dist, up / np.linalg.norm(up)))
        if sin < 1e-6:
            raise InvalidValueError(
                f"up: expected a direction not parallel to the view direction "
                f"{(forward / dist).round(6).tolist()}, got {up.tolist()}"
            )
        fov_y = _v.real("fov_y", self.fov_y, low=0, high=180, low_open=True, high_open=True)
        fov_x = (
            None
            if self.fov_x is None
            else _v.real("fov_x", self.fov_x, low=0, high=180, low_open=True, high_open=True)
        )
        width = _v.integer("width", self.width, low=1, high=MAX_IMAGE_SIDE)
        height = _v.integer("height", self.height, low=1, high=MAX_IMAGE_SIDE)
        projection = _v.choice("projection", self.projection, PROJECTIONS)
        height_world = (
            None
            if self.height_world is None
            else _v.real("height_world", self.height_world, low=0, low_open=True)
        )
        if projection == "orthographic" and height_world is None:
            raise InvalidValueError(
                "height_world: expected the view's full height in world units "
                "for an orthographic camera, got None"
            )
        # An orthographic view may start behind the eye (its rays are parallel): near may be
        # zero or negative there; a perspective one needs near > 0.
        ortho = projection == "orthographic"
        near = (
            None if self.near is None else _v.real("near", self.near, low=None if ortho else 0, low_open=True)
        )
        far = None if self.far is None else _v.real("far", self.far, low=None if ortho else 0, low_open=True)
        if near is not None and far is not None and far <= near:
            raise InvalidValueError(f"far: expected a value > near ({near:g}), got {far:g}")
        for name, value in (
            ("eye", eye),
            ("target", target),
            ("up", up),
            ("fov_y", fov_y),
            ("fov_x", fov_x),
            ("width", width),
            ("height", height),
            ("near", near),
            ("far", far),
            ("projection", projection),
            ("height_world", height_world),
            ("window", self._checked_window(width, height)),
        ):
            object.__setattr__(self, name, value)

    def _checked_window(self, width: int, height: int) -> tuple[int, int, int, int] | None:
        """`window` as four ints, the width x height tile inside the full picture."""
        if self.window is None:
            return None
        try:
            parts = tuple(self.window)
        except TypeError:
            parts = ()
        if len(parts) != 4:
            raise InvalidValueError(
                f"window: expected (x0, y0, full_width, full_height) or None, got {self.window!r}"
            )
        x0, y0 = (_v.integer(n, v, low=0) for n, v in (("window x0", parts[0]), ("window y0", parts[1])))
        full_w, full_h = (
            _v.integer(n, v, low=1)
            for n, v in (("window full_width", parts[2]), ("window full_height", parts[3]))
        )
        if x0 + width > full_w or y0 + height > full_h:
            raise InvalidValueError(
                f"window: expected the {width}x{height} picture to lie inside the "
                f"{full_w}x{full_h} one, got it at column {x0}, row {y0}"
            )
        return (x0, y0, full_w, full_h)

    @classmethod
    def pinhole(
        cls,
        eye,
        target,
        up,
        focal: float,
        sensor_width: float,
        sensor_height: float,
        width: int,
        height: int,
        **kw,
    ) -> Camera:
        """A camera given as a pinhole: focal length and sensor size in the same units (the
        course's `focal`, `W`, `H`), image size in pixels (the course's `N`, `M`)."""
        focal = _v.real("focal", focal, low=0, low_open=True)
        sw = _v.real("sensor_width", sensor_width, low=0, low_open=True)
        sh = _v.real("sensor_height", sensor_height, low=0, low_open=True)
        return cls(
            eye,
            target,
            up,
            fov_y=math.degrees(2 * math.atan(sh / (2 * focal))),
            fov_x=math.degrees(2 * math.atan(sw / (2 * focal))),
            width=width,
            height=height,
            **kw,
        )

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def orthographic(self) -> bool:
        return self.projection == "orthographic"

    @property
    def forward(self) -> np.ndarray:
        """Unit viewing direction, from the eye towards the target."""
        d = np.asarray(self.target) - np.asarray(self.eye)
        return d / np.linalg.norm(d)

    def view_matrix(self) -> np.ndarray:
        """4 x 4 world-to-camera matrix."""
        return look_at(self.eye, self.target, self.up)

    def camera_to_world(self) -> np.ndarray:
        """4 x 4 camera-to-world matrix (camera x right, y up, looking along -z;
        docs/conventions.md section 12)."""
        return np.linalg.inv(self.view_matrix())

    def projection_matrix(self, near: float, far: float) -> np.ndarray:
        """4 x 4 camera-to-clip matrix for the given clip distances (of the `window`'s tile
        of the full picture, where a window is set)."""
        aspect = self.aspect if self.window is None else self.window[2] / self.window[3]
        if self.orthographic:
            half_h = float(self.height_world) / 2  # type: ignore[arg-type]
            p = orthographic(half_h * aspect, half_h, near, far)
        else:
            sy = 1.0 / math.tan(math.radians(self.fov_y) / 2)
            sx = sy / aspect if self.fov_x is None else 1.0 / math.tan(math.radians(self.fov_x) / 2)
            p = perspective(sx, sy, near, far)
        return p if self.window is None else self._window_matrix() @ p

    def _window_matrix(self) -> np.ndarray:
        """4 x 4 clip-space scale and offset that map the window's tile of the full picture's
        NDC square onto the whole NDC square (x right, y up; the tile's row y0 is on top)."""
        x0, y0, full_w, full_h = self.window  # type: ignore[misc]
        sx, sy = full_w / self.width, full_h / self.height
        cx = (2.0 * x0 + self.width) / full_w - 1.0  # the tile's centre in the full NDC
        cy = 1.0 - (2.0 * y0 + self.height) / full_h
        m = np.eye(4)
        m[0, 0], m[0, 3] = sx, -cx * sx  # applied to clip coordinates: the offsets scale with w
        m[1, 1], m[1, 3] = sy, -cy * sy
        return m

    def intrinsics_opencv(self) -> np.ndarray:
        """3 x 3 pinhole matrix ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels, in
        OpenCV's convention (docs/conventions.md section 15, as BOP and COLMAP read it): the
        centre of pixel (row 0, column 0) is at (0, 0), so the centred camera has
        ``cx = width / 2 - 0.5``, ``cy = height / 2 - 0.5``. With `extrinsics_opencv`,
        ``K @ (R @ x_world + t)`` divided by its last entry is the (column, row) of the pixel
        whose centre sees x_world. A `window`'s tile has the full picture's focal lengths and
        its principal point moved by the tile's origin. Orthographic cameras have no K."""
        if self.orthographic:
            raise InvalidValueError(
                "camera: expected a perspective camera for a pinhole matrix K, got an orthographic one"
            )
        x0, y0, full_w, full_h = (0, 0, self.width, self.height) if self.window is None else self.window
        fy = full_h / 2 / math.tan(math.radians(self.fov_y) / 2)
        fx = fy if self.fov_x is None else full_w / 2 / math.tan(math.radians(self.fov_x) / 2)
        return np.array([[fx, 0.0, full_w / 2 - 0.5 - x0], [0.0, fy, full_h / 2 - 0.5 - y0], [0.0, 0.0, 1.0]])

    def extrinsics_opencv(self) -> np.ndarray:
        """3 x 4 world-to-camera matrix ``[R | t]`` in OpenCV axes (camera x right, y down,
        looking along +z; docs/conventions.md section 15): ``x_cam = R @ x_world + t``, the
        OpenGL view matrix with its y and z rows negated (``diag(1, -1, -1)`` times the
        inverse of `camera_to_world`, its first three rows)."""
        return np.diag([1.0, -1.0, -1.0]) @ self.view_matrix()[:3, :]


LIGHT_SPACES = ("world", "camera")


def _space(value) -> str:
    return _v.choice("light space", value, LIGHT_SPACES)


@dataclass(frozen=True, eq=False)
class PointLight(_ValueEquality):
    """A point light (docs/conventions.md section 9): `position`, RGB `intensity` (a scalar means grey), and
    `attenuation` (c, l, q): the intensity at distance d is ``intensity / (c + l d + q d^2)``;
    the default (1, 0, 0) is none. space: "world" (default), or "camera": the position is in
    the camera's frame (x right, y up, looking along -z, origin at the eye), so the light
    moves with the camera."""

    position: Vec3
    intensity: Vec3 = (1.0, 1.0, 1.0)
    attenuation: Vec3 = (1.0, 0.0, 0.0)
    space: str = "world"

    def __post_init__(self):
        object.__setattr__(self, "position", _v.vec3("light position", self.position))
        object.__setattr__(self, "intensity", _v.vec3("light intensity", self.intensity, nonnegative=True))
        att = _v.vec3("light attenuation", self.attenuation)
        if np.any(att < 0) or not np.any(att > 0):
            raise InvalidValueError(
                f"light attenuation: expected (c, l, q) >= 0, not all 0, got {att.tolist()}"
            )
        object.__setattr__(self, "attenuation", att)
        object.__setattr__(self, "space", _space(self.space))


@dataclass(frozen=True, eq=False)
class DirectionalLight(_ValueEquality):
    """A light at infinity whose light travels along `direction` (docs/conventions.md section 9: the vector to
    the light is ``-normalize(direction)`` for every point); RGB `intensity` (a scalar means
    grey). space: "world" (default) or "camera" (the direction is in the camera's frame)."""

    direction: Vec3
    intensity: Vec3 = (1.0, 1.0, 1.0)
    space: str = "world"

    def __post_init__(self):
        d = _v.vec3("light direction", self.direction)
        length = float(np.linalg.norm(d))
        if length == 0:
            raise InvalidValueError("light direction: expected a non-zero vector, got (0, 0, 0)")
        object.__setattr__(self, "direction", d / length)
        object.__setattr__(self, "intensity", _v.vec3("light intensity", self.intensity, nonnegative=True))
        object.__setattr__(self, "space", _space(self.space))


Light = Union[PointLight, DirectionalLight]

WRAP_MODES = ("repeat", "clamp", "mirror")


class Texture:
    """An image for a material's colour (docs/conventions.md section 10): (h, w), (h, w, 3) or
    (h, w, 4) texels, row 0 on top as Pillow and imageio return them; uint8 (value / 255) or floats in [0, 1].
    An alpha channel is dropped (surfaces are opaque). wrap: "repeat" (default), "clamp" or
    "mirror" for both directions, or a pair (wrap_s, wrap_t) for u and v. Compares by identity,
    like a Mesh, and is uploaded once however many materials use it."""

    __slots__ = ("image", "wrap", "__weakref__")

    def __init__(self, image, wrap: str | tuple[str, str] = "repeat"):
        arr = _v.numeric("texture", image, "an image array of shape (h, w), (h, w, 3) or (h, w, 4)")
        if arr.ndim == 3 and arr.shape[2] == 4:
            arr = arr[:, :, :3]
        elif arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[:, :, 0]
        if arr.ndim == 2:
            arr = np.repeat(arr[:, :, None], 3, axis=2)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise InvalidValueError(
                f"texture: expected an image of shape (h, w), (h, w, 3) or "
                f"(h, w, 4), got shape {tuple(np.shape(image))}"
            )
        if max(arr.shape[:2]) > MAX_IMAGE_SIDE:
            raise InvalidValueError(
                f"texture: expected sides of at most {MAX_IMAGE_SIDE} texels, "
                f"got {arr.shape[1]}x{arr.shape[0]}"
            )
        if arr.dtype == np.uint8:
            texels = arr
        elif arr.dtype == bool or np.issubdtype(arr.dtype, np.integer):
            raise InvalidTypeError(
                f"texture: expected uint8 texels or floats in [0, 1], got dtype {arr.dtype}"
            )
        else:
            texels = arr.astype(np.float32)
            if not np.all(np.isfinite(texels)) or texels.min() < 0 or texels.max() > 1:
                raise InvalidValueError(
                    f"texture: expected float texels in [0, 1], got values from "
                    f"{np.nanmin(texels):g} to {np.nanmax(texels):g}"
                )
        pair = (wrap, wrap) if isinstance(wrap, str) else tuple(wrap)
        if len(pair) != 2:
            raise InvalidValueError(
                f"texture wrap: expected a mode or a pair (wrap_s, wrap_t) of "
                f"{', '.join(map(repr, WRAP_MODES))}, got {wrap!r}"
            )
        self.image = _frozen(texels)
        self.wrap = tuple(_v.choice("texture wrap", w, WRAP_MODES) for w in pair)

    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    @property
    def height(self) -> int:
        return int(self.image.shape[0])

    def texels(self) -> np.ndarray:
        """(h, w, 3) float64 texel values in [0, 1]."""
        if self.image.dtype == np.uint8:
            return self.image / 255.0
        return self.image.astype(np.float64)

    def __repr__(self) -> str:
        return f"Texture({self.width}x{self.height}, {self.image.dtype}, wrap={self.wrap})"


@dataclass(frozen=True, eq=False)
class Material(_ValueEquality):
    """Phong material (docs/conventions.md sections 1, 9, 10): ambient, diffuse and specular coefficients, the
    Phong exponent, the surface colour used where the mesh has no vertex colours, an optional
    `texture` (a `Texture`, or an image array made into one) that multiplies the colour at
    each point through the mesh's uv, and `two_sided`: light the side of a triangle the eye
    sees (the normal flipped towards the eye where the eye is behind the triangle's plane)."""

    ka: float = 0.1
    kd: float = 0.8
    ks: float = 0.5
    shininess: float = 32.0
    color: Vec3 = (0.8, 0.8, 0.8)
    texture: Texture | None = None
    two_sided: bool = False

    def __post_init__(self):
        for name in ("ka", "kd", "ks", "shininess"):
            object.__setattr__(self, name, _v.real(name, getattr(self, name), low=0))
        object.__setattr__(self, "color", _v.vec3("color", self.color, unit_range=True))
        if self.texture is not None and not isinstance(self.texture, Texture):
            object.__setattr__(self, "texture", Texture(self.texture))
        if not isinstance(self.two_sided, (bool, np.bool_)):
            raise InvalidTypeError(f"two_sided: expected True or False, got {describe(self.two_sided)}")
        object.__setattr__(self, "two_sided", bool(self.two_sided))


def _transform(value) -> np.ndarray:
    m = _v.as_array("transform", value, (4, 4))
    if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise InvalidValueError(
            f"transform: expected an affine 4x4 matrix whose last row is "
            f"0 0 0 1, got last row {m[3].tolist()}"
        )
    largest = float(np.abs(m).max())
    if largest > MAX_TRANSFORM_ENTRY:
        raise InvalidValueError(
            f"transform: expected entries of at most {MAX_TRANSFORM_ENTRY:.3g} in size (the float32 "
            f"range the renderers draw in), got one of {largest:.3g}"
        )
    linear = m[:3, :3]
    scale = float(np.abs(linear).max())
    if scale == 0 or abs(float(np.linalg.det(linear))) <= 1e-12 * scale**3:
        raise InvalidValueError(
            f"transform: expected an invertible matrix, got one whose 3x3 part "
            f"is singular: {linear.round(6).tolist()}"
        )
    return m


@dataclass(frozen=True, eq=False)
class Object(_ValueEquality):
    """One mesh placed in a scene (docs/conventions.md section 9): `mesh`, its `material`, and `transform`, a
    4x4 affine model matrix (last row 0 0 0 1, invertible; a mirror is allowed) taking the
    mesh's own coordinates to the world's; None means the identity. `name` is for people
    (files give their node names). One Mesh in many Objects is uploaded once."""

    mesh: Mesh
    material: Material = field(default_factory=Material)
    transform: np.ndarray | None = None
    name: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "mesh", as_mesh(self.mesh))
        if not isinstance(self.material, Material):
            raise InvalidTypeError(f"material: expected a glphong.Material, got {describe(self.material)}")
        m = np.eye(4) if self.transform is None else _transform(self.transform)
        object.__setattr__(self, "transform", _frozen(m))
        if self.name is not None and not isinstance(self.name, str):
            raise InvalidTypeError(f"name: expected a string or None, got {describe(self.name)}")

    @property
    def normal_matrix(self) -> np.ndarray:
        """3 x 3 ``(M^-1)^T`` of the transform's linear part: takes normals to the world."""
        cached = self.__dict__.get("_normal_matrix")
        if cached is None:
            cached = _frozen(np.linalg.inv(self.transform[:3, :3]).T)  # type: ignore[index]
            object.__setattr__(self, "_normal_matrix", cached)
        return cached

    def world_bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned box around the transformed mesh box (encloses the object)."""
        lo, hi = self.mesh.bounds
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        m = self.transform
        world = corners @ m[:3, :3].T + m[:3, 3]  # type: ignore[index]
        return np.stack([world.min(0), world.max(0)])

    def __repr__(self) -> str:
        name = f"{self.name!r}, " if self.name else ""
        return f"Object({name}{self.mesh!r})"


def default_lights() -> tuple[Light, ...]:
    """The rig that a scene without `lights` gets, and mesh files too: a key light from above
    right of the camera and a dimmer, cooler fill from the left, both fixed to the camera
    (directional, so they suit a model of any size and stay in front as the camera moves)."""
    return (
        DirectionalLight((-0.45, -0.55, -1.0), (0.85, 0.85, 0.8), space="camera"),
        DirectionalLight((0.9, -0.2, -0.5), (0.3, 0.32, 0.4), space="camera"),
    )


_NO_MESH = object()


@dataclass(frozen=True, eq=False, init=False)
class Scene(_ValueEquality):
    """Everything one frame needs (docs/conventions.md section 9): objects, camera, lights, ambient intensity
    (RGB, the formula's Ia) and background colour (RGB in [0, 1]).

    objects: a sequence of `Object`s (a bare `Mesh` or ``trimesh.Trimesh`` in it gets
    `material`), a single `Mesh`, or a ``trimesh.Scene`` (its nodes, `glphong.from_trimesh_scene`).
    An `Object` keeps its own material wherever it goes. A scene of one object is the one-mesh
    scene of earlier releases: `scene.material` is its object's material, and a `material`
    given to it (``Scene(mesh, camera, lights, material)``, ``dataclasses.replace(scene,
    material=m)``) is what that object is drawn with; in a scene of several objects `material`
    is only what bare meshes get. lights: `PointLight`s and
    `DirectionalLight`s; None (not given) means `default_lights()`, `[]` means none.
    background: RGB, RGBA, or None for a transparent background (alpha 0 where nothing is
    drawn; the colour there is black); `background_alpha` holds that alpha.
    ``dataclasses.replace(scene, mesh=m)`` swaps the mesh of a one-object scene.
    """

    objects: tuple[Object, ...]
    camera: Camera
    lights: tuple[Light, ...]
    ambient: Vec3
    background: Vec3
    background_alpha: float

    def __init__(
        self,
        objects=None,
        camera=None,
        lights=None,
        material=None,
        ambient=(0.2, 0.2, 0.2),
        background=(0.0, 0.0, 0.0),
        background_alpha=None,
        *,
        mesh=_NO_MESH,
    ):
        if material is not None and not isinstance(material, Material):
            raise InvalidTypeError(f"material: expected a glphong.Material, got {describe(material)}")
        given = material
        material = Material() if material is None else material
        if mesh is not _NO_MESH:  # the one-mesh keyword of earlier releases, and replace(mesh=)
            mesh = as_mesh(mesh, "mesh")
            if objects is not None:
                current = _objects_tuple(objects, material)
                if len(current) > 1:
                    raise InvalidValueError(
                        "mesh: a scene of several objects has no single mesh to "
                        "replace; give `objects` instead"
                    )
                objects = (dataclasses.replace(current[0], mesh=mesh),)  # its material, transform
            else:
                objects = mesh
        if objects is None:
            raise InvalidTypeError(
                "objects: expected a glphong.Mesh or a sequence of glphong.Object, got None"
            )
        if _is_trimesh_scene(objects) and trimesh_scene_objects is not None:
            objects = trimesh_scene_objects(objects)
        if _is_trimesh(objects):
            objects = as_mesh(objects, "objects")
        objs = (
            (Object(objects, material),) if isinstance(objects, Mesh) else _objects_tuple(objects, material)
        )
        if given is not None and len(objs) == 1 and objs[0].material is not given:
            objs = (dataclasses.replace(objs[0], material=given),)  # the one-object scene's material
        if not isinstance(camera, Camera):
            raise InvalidTypeError(f"camera: expected a glphong.Camera, got {describe(camera)}")
        if lights is None:
            lights = default_lights()
        elif isinstance(lights, (PointLight, DirectionalLight)):
            lights = (lights,)
        else:
            try:
                lights = tuple(lights)
            except TypeError:
                raise InvalidTypeError(
                    f"lights: expected a sequence of glphong.PointLight or "
                    f"glphong.DirectionalLight, got {describe(lights)}"
                ) from None
        for i, light in enumerate(lights):
            if not isinstance(light, (PointLight, DirectionalLight)):
                raise InvalidTypeError(
                    f"lights[{i}]: expected a glphong.PointLight or "
                    f"glphong.DirectionalLight, got {describe(light)}"
                )
        if background is None:
            rgb, alpha = np.zeros(3), 0.0
        else:
            arr = np.asarray(background) if isinstance(background, (list, tuple, np.ndarray)) else None
            if arr is not None and arr.shape == (4,):
                alpha = _v.real("background alpha", arr[3], low=0, high=1)
                rgb = _v.vec3("background", arr[:3], unit_range=True)
            else:
                rgb, alpha = _v.vec3("background", background, unit_range=True), 1.0
        if background_alpha is not None:
            alpha = _v.real("background_alpha", background_alpha, low=0, high=1)
        for name, value in (
            ("objects", objs),
            ("camera", camera),
            ("lights", lights),
            ("_material", material),
            ("ambient", _v.vec3("ambient", ambient, nonnegative=True)),
            ("background", rgb),
            ("background_alpha", alpha),
        ):
            object.__setattr__(self, name, value)

    # -- one-object access (earlier releases' Scene held one mesh) --------------------------------

    @property
    def material(self) -> Material:
        """The material of a one-object scene's object; in a scene of several objects, the one
        its bare meshes got (each `Object` has its own)."""
        if len(self.objects) == 1:
            return self.objects[0].material
        return self.__dict__["_material"]

    @property
    def mesh(self) -> Mesh:
        """The mesh of a one-object scene (a scene of several objects has no single mesh)."""
        return self._only().mesh

    @property
    def transparent(self) -> bool:
        """Whether the background is (partly) transparent, so pictures carry alpha."""
        return self.background_alpha < 1.0

    def _only(self) -> Object:
        if len(self.objects) != 1:
            from .errors import GlphongError

            raise GlphongError(f"this scene holds {len(self.objects)} objects, not one: use scene.objects")
        return self.objects[0]

    # -- derived --------------------------------------------------------------------------------

    def bounds(self) -> np.ndarray:
        """(2, 3) world-space axis-aligned box enclosing every object."""
        cached = self.__dict__.get("_bounds")
        if cached is None:
            boxes = np.array([o.world_bounds() for o in self.objects])
            cached = _frozen(np.stack([boxes[:, 0].min(0), boxes[:, 1].max(0)]))
            object.__setattr__(self, "_bounds", cached)
        return cached

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre, radius) of the sphere around the world box of all objects."""
        lo, hi = self.bounds()
        return (lo + hi) / 2, float(np.linalg.norm(hi - lo) / 2)

    def world_lights(self) -> tuple[Light, ...]:
        """The lights with every camera-fixed one turned into world coordinates for this
        camera (docs/conventions.md section 9): what both renderers light with."""
        cached = self.__dict__.get("_world_lights")
        if cached is None:
            to_world = None
            out = []
            for light in self.lights:
                if light.space == "camera":
                    if to_world is None:
                        to_world = self.camera.camera_to_world()
                    if isinstance(light, PointLight):
                        p = to_world[:3, :3] @ light.position + to_world[:3, 3]
                        light = PointLight(p, light.intensity, light.attenuation)
                    else:
                        light = DirectionalLight(to_world[:3, :3] @ light.direction, light.intensity)
                out.append(light)
            cached = tuple(out)
            object.__setattr__(self, "_world_lights", cached)
        return cached

    def clip_range(self) -> tuple[float, float]:
        """(near, far): the camera's own, or a range that encloses the scene's bounding sphere
        as seen along the view direction (with a margin; near > 0 for a perspective camera)."""
        cam = self.camera
        centre, radius = self.bounding_sphere()
        forward = cam.forward
        depth = float(np.dot(centre - cam.eye, forward))
        radius = max(radius, 1e-9 * max(1.0, abs(depth)))
        if cam.orthographic:
            far = cam.far if cam.far is not None else depth + radius * 1.01
            near = cam.near if cam.near is not None else depth - radius * 1.01
            if far <= near:
                far = near + max(abs(near), radius, 1e-12)
            return near, far
        far = cam.far if cam.far is not None else max(depth + radius * 1.01, radius * 1e-3)
        near = cam.near if cam.near is not None else max(depth - radius * 1.01, far * 1e-4)
        if far <= near:
            far = near * 2.0
        return near, far

    def mvp(self) -> np.ndarray:
        """4 x 4 world-to-clip matrix (projection @ view); computed once per Scene."""
        cached = self.__dict__.get("_mvp")
        if cached is None:
            near, far = self.clip_range()
            cached = self.camera.projection_matrix(near, far) @ self.camera.view_matrix()
            cached.flags.writeable = False
            object.__setattr__(self, "_mvp", cached)  # a Scene is immutable, so this stays true
        return cached

    def surface_colors(self) -> np.ndarray:
        """(V, 3) per-vertex surface colour of a one-object scene: the mesh's colours, or the
        material colour."""
        obj = self._only()
        if obj.mesh.colors is not None:
            return obj.mesh.colors
        return np.broadcast_to(obj.material.color, obj.mesh.vertices.shape)


def _objects_tuple(objects, material: Material) -> tuple[Object, ...]:
    if isinstance(objects, Object):
        return (objects,)
    if isinstance(objects, (str, bytes)):
        raise InvalidTypeError(
            f"objects: expected a glphong.Mesh or a sequence of glphong.Object, got {describe(objects)}"
        )
    try:
        items = tuple(objects)
    except TypeError:
        raise InvalidTypeError(
            f"objects: expected a glphong.Mesh or a sequence of glphong.Object, got {describe(objects)}"
        ) from None
    if not items:
        raise InvalidValueError("objects: expected at least one object, got an empty sequence")
    out = []
    for i, item in enumerate(items):
        if _is_trimesh(item):
            item = as_mesh(item, f"objects[{i}]")
        if isinstance(item, Mesh):
            item = Object(item, material)
        elif not isinstance(item, Object):
            raise InvalidTypeError(
                f"objects[{i}]: expected a glphong.Object or glphong.Mesh, got {describe(item)}"
            )
        out.append(item)
    return tuple(out)
