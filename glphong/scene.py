"""The scene model: Mesh, Camera, PointLight, Material, Scene.

Plain, immutable data, validated once when built (CONVENTIONS 3 and 4). Both renderers read
these and nothing else. Use ``dataclasses.replace(obj, field=...)`` for a changed copy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Optional, Sequence, Tuple

import numpy as np

from . import validate as _v
from .errors import InvalidTypeError, InvalidValueError, describe
from .normals import split_sharp_edges, vertex_normals
from .transforms import look_at, perspective

#: The largest image side the scene model accepts (a sanity bound, as large as any GL driver
#: allows today); each GPU backend checks its own context's limits (CONVENTIONS 8).
MAX_IMAGE_SIDE = 32768


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr)
    arr.flags.writeable = False
    return arr


class Mesh:
    """A triangle mesh.

    vertices: (V, 3) world positions. faces: (F, 3) vertex indices, counter-clockwise seen
    from outside. colors: optional (V, 3) RGB in [0, 1] (uint8 is read as 0..255). normals:
    optional (V, 3) vertex normals; computed with `vertex_normals` (lazily, cached) when absent.
    crease_angle: optional, degrees in [0, 180]: where faces meet at more than this angle the
    vertex is split (`glphong.normals.split_sharp_edges`), so the Mesh holds more vertices,
    its faces re-indexed, colours carried along, and the edge shades hard; None (the default)
    keeps one smooth normal a vertex (CONVENTIONS 3). Not with `normals`.
    The arrays are copied and made read-only, so a Mesh never changes after it is built.
    """

    __slots__ = ("vertices", "faces", "colors", "crease_angle", "_normals", "_bounds", "__weakref__")

    def __init__(self, vertices, faces, colors=None, normals=None, crease_angle=None):
        verts = _v.as_array("vertices", vertices, (-1, 3))
        if len(verts) == 0:
            raise InvalidValueError("vertices: expected at least one vertex, got an empty array")
        faces = _faces("faces", faces, len(verts))
        if colors is not None:
            colors = _colors("colors", colors, len(verts))
        if normals is not None:
            normals = _v.as_array("normals", normals, (len(verts), 3))
            length = np.linalg.norm(normals, axis=1)
            normals = np.where(length[:, None] > 0, normals / np.maximum(length, 1e-300)[:, None],
                               np.array([0.0, 0.0, 1.0]))
        if crease_angle is not None:
            if normals is not None:
                raise InvalidValueError("crease_angle: expected None when normals are given (the "
                                        f"normals decide the shading), got {crease_angle!r}")
            crease_angle = _v.real("crease_angle", crease_angle, low=0, high=180)
            faces, source, normals = split_sharp_edges(verts, faces, crease_angle)
            verts = verts[source]
            colors = None if colors is None else colors[source]
        self.crease_angle = crease_angle
        self.vertices = _frozen(verts)
        self.faces = _frozen(faces)
        self.colors = None if colors is None else _frozen(colors)
        self._normals = None if normals is None else _frozen(normals)
        self._bounds = None

    @classmethod
    def from_trimesh(cls, mesh, crease_angle: float | None = None) -> Mesh:
        """A Mesh of a ``trimesh.Trimesh``: its vertices and faces as they are, its vertex
        colours where it has them (`visual.kind == "vertex"`)."""
        vertices, faces = getattr(mesh, "vertices", None), getattr(mesh, "faces", None)
        if vertices is None or faces is None:
            raise InvalidTypeError(f"mesh: expected a trimesh.Trimesh, got {describe(mesh)}")
        colors = None
        visual = getattr(mesh, "visual", None)
        if visual is not None and getattr(visual, "kind", None) == "vertex":
            colors = np.asarray(visual.vertex_colors, dtype=np.uint8)
        return cls(np.asarray(vertices), np.asarray(faces), colors=colors, crease_angle=crease_angle)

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

    def bounding_sphere(self) -> Tuple[np.ndarray, float]:
        """(centre, radius) of a sphere around the box: cheap and always encloses the mesh."""
        lo, hi = self.bounds
        centre = (lo + hi) / 2
        return centre, float(np.linalg.norm(hi - lo) / 2)

    def __repr__(self) -> str:
        crease = "" if self.crease_angle is None else f", crease_angle={self.crease_angle:g}"
        return (f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces, "
                f"colors={'yes' if self.colors is not None else 'no'}{crease})")


def as_mesh(mesh, name: str = "mesh") -> Mesh:
    """`mesh` if it is a `Mesh`; a ``trimesh.Trimesh`` made into one (`Mesh.from_trimesh`)."""
    if isinstance(mesh, Mesh):
        return mesh
    if type(mesh).__name__ == "Trimesh" and type(mesh).__module__.startswith("trimesh"):
        return Mesh.from_trimesh(mesh)
    raise InvalidTypeError(f"{name}: expected a glphong.Mesh or a trimesh.Trimesh, got {describe(mesh)}")


def _faces(name: str, faces, n_vertices: int) -> np.ndarray:
    arr = _v.numeric(name, faces, "integer vertex indices of shape (F, 3)")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidValueError(f"{name}: expected shape (F, 3), got shape {tuple(arr.shape)}")
    if len(arr) == 0:
        raise InvalidValueError(f"{name}: expected at least one triangle, got an empty array")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise InvalidValueError(f"{name}: expected whole-number vertex indices, got non-integer "
                                    f"values such as {arr[arr != np.round(arr)][:1].tolist() or 'NaN'}")
    lo, hi = arr.min(), arr.max()
    if lo < 0 or hi >= n_vertices:
        raise InvalidValueError(f"{name}: expected indices in [0, {n_vertices - 1}] for {n_vertices} "
                                f"vertices, got indices from {lo:g} to {hi:g}")
    return arr.astype(np.int64)


def _colors(name: str, colors, n_vertices: int) -> np.ndarray:
    raw = _v.to_numpy(name, colors, f"an array of shape ({n_vertices}, 3)") if not isinstance(
        colors, (str, bytes)) else colors
    if isinstance(raw, np.ndarray) and raw.ndim == 2 and raw.shape[1] == 4:
        raw = raw[:, :3]  # RGBA from a mesh file: alpha is not used
    arr = _v.as_array(name, raw, (n_vertices, 3))
    if isinstance(raw, np.ndarray) and raw.dtype == np.uint8:
        arr = arr / 255.0
    if np.any((arr < 0) | (arr > 1)):
        raise InvalidValueError(f"{name}: expected RGB values in [0, 1], got values from "
                                f"{arr.min():g} to {arr.max():g}")
    return arr


class _ValueEquality:
    """== and hash by value for the frozen dataclasses below, whose fields hold NumPy arrays
    (the generated ones would ask an array for its truth value). A Mesh compares by identity."""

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


@dataclass(frozen=True, eq=False)
class Camera(_ValueEquality):
    """A perspective look-at camera (OpenGL / gluLookAt conventions, CONVENTIONS 4).

    eye, target, up: world 3-vectors; fov_y: vertical field of view in degrees, in (0, 180);
    width, height: image size in pixels. fov_x: horizontal field of view in degrees, derived
    from fov_y and the aspect ratio when None (set by `Camera.pinhole`). near, far: clip
    distances, derived from the scene's bounds when None.
    """

    eye: Sequence[float]
    target: Sequence[float]
    up: Sequence[float] = (0.0, 1.0, 0.0)
    fov_y: float = 45.0
    width: int = 512
    height: int = 512
    fov_x: Optional[float] = None
    near: Optional[float] = None
    far: Optional[float] = None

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
            raise InvalidValueError(f"up: expected a direction not parallel to the view direction "
                                    f"{(forward / dist).round(6).tolist()}, got {up.tolist()}")
        fov_y = _v.real("fov_y", self.fov_y, low=0, high=180, low_open=True, high_open=True)
        fov_x = None if self.fov_x is None else _v.real("fov_x", self.fov_x, low=0, high=180,
                                                          low_open=True, high_open=True)
        width = _v.integer("width", self.width, low=1, high=MAX_IMAGE_SIDE)
        height = _v.integer("height", self.height, low=1, high=MAX_IMAGE_SIDE)
        near = None if self.near is None else _v.real("near", self.near, low=0, low_open=True)
        far = None if self.far is None else _v.real("far", self.far, low=0, low_open=True)
        if near is not None and far is not None and far <= near:
            raise InvalidValueError(f"far: expected a value > near ({near:g}), got {far:g}")
        for name, value in (("eye", eye), ("target", target), ("up", up), ("fov_y", fov_y),
                            ("fov_x", fov_x), ("width", width), ("height", height),
                            ("near", near), ("far", far)):
            object.__setattr__(self, name, value)

    @classmethod
    def pinhole(cls, eye, target, up, focal: float, sensor_width: float, sensor_height: float,
                width: int, height: int, **kw) -> "Camera":
        """A camera given as a pinhole: focal length and sensor size in the same units (the
        course's `focal`, `W`, `H`), image size in pixels (the course's `N`, `M`)."""
        focal = _v.real("focal", focal, low=0, low_open=True)
        sw = _v.real("sensor_width", sensor_width, low=0, low_open=True)
        sh = _v.real("sensor_height", sensor_height, low=0, low_open=True)
        return cls(eye, target, up, fov_y=math.degrees(2 * math.atan(sh / (2 * focal))),
                   fov_x=math.degrees(2 * math.atan(sw / (2 * focal))), width=width,
                   height=height, **kw)

    @property
    def aspect(self) -> float:
        return self.width / self.height

    def view_matrix(self) -> np.ndarray:
        """4 x 4 world-to-camera matrix."""
        return look_at(self.eye, self.target, self.up)

    def projection_matrix(self, near: float, far: float) -> np.ndarray:
        """4 x 4 camera-to-clip matrix for the given clip distances."""
        sy = 1.0 / math.tan(math.radians(self.fov_y) / 2)
        sx = sy / self.aspect if self.fov_x is None else 1.0 / math.tan(math.radians(self.fov_x) / 2)
        return perspective(sx, sy, near, far)


@dataclass(frozen=True, eq=False)
class PointLight(_ValueEquality):
    """A point light: world `position` and RGB `intensity` (a scalar means grey)."""

    position: Sequence[float]
    intensity: Sequence[float] = (1.0, 1.0, 1.0)

    def __post_init__(self):
        object.__setattr__(self, "position", _v.vec3("light position", self.position))
        object.__setattr__(self, "intensity", _v.vec3("light intensity", self.intensity,
                                                      nonnegative=True))


@dataclass(frozen=True, eq=False)
class Material(_ValueEquality):
    """Phong material: ambient, diffuse and specular coefficients, the Phong exponent, and
    the surface colour used where the mesh has no vertex colours."""

    ka: float = 0.1
    kd: float = 0.8
    ks: float = 0.5
    shininess: float = 32.0
    color: Sequence[float] = (0.8, 0.8, 0.8)

    def __post_init__(self):
        for name in ("ka", "kd", "ks", "shininess"):
            object.__setattr__(self, name, _v.real(name, getattr(self, name), low=0))
        object.__setattr__(self, "color", _v.vec3("color", self.color, unit_range=True))


@dataclass(frozen=True, eq=False)
class Scene(_ValueEquality):
    """Everything one frame needs: mesh, camera, point lights, material, ambient intensity
    (RGB, the formula's Ia) and background colour (RGB in [0, 1])."""

    mesh: Mesh
    camera: Camera
    lights: Tuple[PointLight, ...] = ()
    material: Material = field(default_factory=Material)
    ambient: Sequence[float] = (0.2, 0.2, 0.2)
    background: Sequence[float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "mesh", as_mesh(self.mesh))
        if not isinstance(self.camera, Camera):
            raise InvalidTypeError(f"camera: expected a glphong.Camera, got {describe(self.camera)}")
        if isinstance(self.lights, PointLight):
            lights = (self.lights,)
        else:
            try:
                lights = tuple(self.lights)
            except TypeError:
                raise InvalidTypeError(f"lights: expected a sequence of glphong.PointLight, got "
                                       f"{describe(self.lights)}") from None
        for i, light in enumerate(lights):
            if not isinstance(light, PointLight):
                raise InvalidTypeError(f"lights[{i}]: expected a glphong.PointLight, got {describe(light)}")
        if not isinstance(self.material, Material):
            raise InvalidTypeError(f"material: expected a glphong.Material, got {describe(self.material)}")
        object.__setattr__(self, "lights", lights)
        object.__setattr__(self, "ambient", _v.vec3("ambient", self.ambient, nonnegative=True))
        object.__setattr__(self, "background", _v.vec3("background", self.background, unit_range=True))

    def _repr_png_(self) -> bytes:
        """A small preview for notebooks (`glphong.notebook.preview`), as PNG bytes."""
        from .io import encode_png
        from .notebook import preview
        return encode_png(preview(self))

    def clip_range(self) -> Tuple[float, float]:
        """(near, far): the camera's own, or a range that encloses the mesh's bounding sphere
        as seen along the view direction (with a margin, and near > 0)."""
        cam = self.camera
        centre, radius = self.mesh.bounding_sphere()
        forward = cam.target - cam.eye
        forward = forward / np.linalg.norm(forward)
        depth = float(np.dot(centre - cam.eye, forward))
        radius = max(radius, 1e-9 * max(1.0, abs(depth)))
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
        """(V, 3) per-vertex surface colour: the mesh's colours, or the material colour."""
        if self.mesh.colors is not None:
            return self.mesh.colors
        return np.broadcast_to(self.material.color, self.mesh.vertices.shape)
