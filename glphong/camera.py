"""The camera of the scene model (docs/conventions.md section 4): where it looks from, its
projection (perspective or orthographic), its image size and tile window, and the clip range
that encloses a scene."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import validate as _v
from .errors import InvalidValueError
from .transforms import look_at, orthographic, perspective
from .value_types import Vec3, _ValueEquality

#: The largest image side the scene model accepts (a sanity bound, as large as any GL driver
#: allows today); each GPU backend checks its own context's limits (docs/conventions.md section 8).
MAX_IMAGE_SIDE = 32768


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
        # Python floats: this runs for every camera of an orbit, and NumPy's norm and cross
        # cost more than the arithmetic for 3-vectors.
        (ex, ey, ez), (tx, ty, tz) = eye.tolist(), target.tolist()
        fx, fy, fz = tx - ex, ty - ey, tz - ez
        dist = math.sqrt(fx * fx + fy * fy + fz * fz)
        if dist <= 1e-12 * max(1.0, abs(ex), abs(ey), abs(ez)):
            raise InvalidValueError(f"eye, target: expected two different points, got both at {eye.tolist()}")
        ux, uy, uz = up.tolist()
        up_length = math.sqrt(ux * ux + uy * uy + uz * uz)
        if up_length == 0:
            raise InvalidValueError("up: expected a non-zero vector, got (0, 0, 0)")
        forward = (target - eye) / dist
        cx, cy, cz = fy * uz - fz * uy, fz * ux - fx * uz, fx * uy - fy * ux
        sin = math.sqrt(cx * cx + cy * cy + cz * cz) / (dist * up_length)
        if sin < 1e-6:
            raise InvalidValueError(
                f"up: expected a direction not parallel to the view direction "
                f"{forward.round(6).tolist()}, got {up.tolist()}"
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
        x, y, z = d.tolist()
        return d / math.sqrt(x * x + y * y + z * z)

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


def clip_range(cam: Camera, centre: np.ndarray, radius: float) -> tuple[float, float]:
    """(near, far) of `cam`: its own, or a range that encloses the sphere (`centre`, `radius`)
    as seen along the view direction (with a margin; near > 0 for a perspective camera). The
    one rule of `Scene.clip_range` and of the GPU's frame plan."""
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
