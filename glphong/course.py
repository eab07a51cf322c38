"""The course-compatible API: the assignment's names and argument layouts.

The assignment ("Gouraud and Phong shading with the Phong lighting model") wrote its code
against these functions; this module gives them, done right (docs/conventions.md section 1):

- vectors are (3,) arrays; ``verts`` is 3 x Nv, ``faces`` 3 x Nt (vertex indices, a triangle a
  column), ``vert_colors`` 3 x Nv (RGB in [0, 1]); ``lights`` a list of `PointLight`;
- `light` evaluates the lighting formula at one point; `shade_gouraud` and `shade_phong`
  shade one triangle into an image with the oracle's rasteriser, lighting each pixel at its own
  world position (the seed lit every pixel at the triangle's centroid, so its edges showed);
- `render_object` renders a whole object through the GPU renderer with the course's framing,
  which is mirrored left-right against the main API (docs/conventions.md section 4); `project` is that
  framing's camera step, for a loop of your own over `shade_phong`.

    from glphong.course import PhongMaterial, PointLight, render_object
    mat = PhongMaterial(0.1, 0.8, 1.0, 1)
    img = render_object("phong", 70, eye, lookat, up, (1, 1, 1), 512, 512, 15, 15,
                        verts, vert_colors, faces, mat, [PointLight((0, 1e4, 0), (1, 1, 1))],
                        (0.2, 0.2, 0.2))          # 512 x 512 x 3 float32, row 0 on top
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import course_files as _course_files
from . import mesh as _mesh
from . import scene as _scene
from . import validate as _v
from .errors import InvalidTypeError, InvalidValueError, describe
from .lighting import phong_lighting
from .normals import vertex_normals
from .scene import Camera, Material, Scene

__all__ = [
    "PhongMaterial",
    "PointLight",
    "light",
    "calculate_normals",
    "shade_gouraud",
    "shade_phong",
    "render_object",
    "project",
    "course_camera",
    "course_scene",
    "read_course_file",
    "render_course_framed",
]

#: The course's shader names (and the main API's third mode, beyond the seed).
SHADERS = ("gouraud", "phong", "flat")


def read_course_file(path) -> dict:
    """The scene dict of a course ``.npy`` file (docs/conventions.md section 7), read without
    running anything stored in it: use this, not ``np.load(path, allow_pickle=True)``, which calls
    whatever a hostile file names. The file may hold only NumPy arrays, dtypes and scalars, dicts,
    lists, tuples, strings, numbers and None; anything else raises `SceneFileError` naming it."""
    return _course_files.read_course_dict(path)


# -- materials and lights ---------------------------------------------------------------------


@dataclass(frozen=True)
class PhongMaterial:
    """The course's material: ambient, diffuse and specular coefficients `ka`, `kd`, `ks`
    (>= 0) and the Phong exponent `n` (>= 0). Ints and NumPy scalars are accepted and kept
    as Python floats."""

    ka: float
    kd: float
    ks: float
    n: float

    def __post_init__(self):
        for name in ("ka", "kd", "ks", "n"):
            object.__setattr__(self, name, _v.real(name, getattr(self, name), low=0))

    def to_material(self, color=(0.8, 0.8, 0.8)) -> Material:
        """The main API's `glphong.Material` with the same coefficients."""
        return Material(ka=self.ka, kd=self.kd, ks=self.ks, shininess=self.n, color=color)


@dataclass(frozen=True)
class PointLight:
    """The course's point light: world position `pos` (3,) and RGB `intensity` (3,), >= 0
    (a scalar means grey)."""

    pos: Sequence[float]
    intensity: Sequence[float]

    def __post_init__(self):
        object.__setattr__(self, "pos", _v.vec3("pos", self.pos))
        object.__setattr__(self, "intensity", _v.vec3("intensity", self.intensity, nonnegative=True))

    def to_light(self) -> _scene.PointLight:
        """The main API's `glphong.PointLight`."""
        return _scene.PointLight(self.pos, self.intensity)


def _material(mat) -> PhongMaterial:
    if not isinstance(mat, PhongMaterial):
        raise InvalidTypeError(f"mat: expected a glphong.course.PhongMaterial, got {describe(mat)}")
    return mat


def _lights(lights) -> tuple[_scene.PointLight, ...]:
    """Course lights (a `PointLight` or a sequence of them) as main-API lights; a
    `glphong.PointLight` is taken as it is."""
    if isinstance(lights, (PointLight, _scene.PointLight)):
        lights = [lights]
    if isinstance(lights, (str, bytes, np.ndarray)) or not hasattr(lights, "__iter__"):
        raise InvalidTypeError(
            f"lights: expected a list of glphong.course.PointLight, got {describe(lights)}"
        )
    out = []
    for i, item in enumerate(lights):
        if isinstance(item, PointLight):
            out.append(item.to_light())
        elif isinstance(item, _scene.PointLight):
            out.append(item)
        else:
            raise InvalidTypeError(f"lights[{i}]: expected a glphong.course.PointLight, got {describe(item)}")
    return tuple(out)


# -- lighting at a point, normals ------------------------------------------------------------


def light(point, normal, vcolor, cam_pos, mat: PhongMaterial, lights, light_amb) -> np.ndarray:
    """The lit colour at one point, (3,) float64 in [0, 1] (the formula of docs/conventions.md section 1).

    point: (3,) world position lit; normal: (3,) surface normal (normalised here; a zero
    normal gets ambient light only); vcolor: (3,) surface colour in [0, 1]; cam_pos: (3,)
    eye position; mat: `PhongMaterial`; lights: list of `PointLight`; light_amb: (3,) ambient
    intensity Ia. Back-lit points get the ambient term only: never negative, never NaN.
    """
    point = _v.vec3("point", point)
    normal = _v.vec3("normal", normal)
    vcolor = _v.vec3("vcolor", vcolor, unit_range=True)
    cam_pos = _v.vec3("cam_pos", cam_pos)
    mat = _material(mat)
    main_lights = _lights(lights)
    light_amb = _v.vec3("light_amb", light_amb, nonnegative=True)
    return phong_lighting(
        point[None],
        normal[None],
        vcolor[None],
        cam_pos,
        main_lights,
        mat.ka,
        mat.kd,
        mat.ks,
        mat.n,
        light_amb,
    )[0]


def _course_verts(name: str, verts) -> np.ndarray:
    return _v.as_array(name, verts, (3, -1))


def _course_faces(name: str, faces, n_vertices: int) -> np.ndarray:
    """3 x Nt vertex indices, checked; returned as Nt x 3 int64."""
    arr = _v.numeric(name, faces, "integer vertex indices of shape (3, Nt)")
    if arr.ndim != 2 or arr.shape[0] != 3:
        raise InvalidValueError(
            f"{name}: expected shape (3, Nt), a triangle a column, got shape {tuple(arr.shape)}"
        )
    return _mesh._faces(name, arr.T, n_vertices)


def calculate_normals(verts, faces) -> np.ndarray:
    """Unit vertex normals, 3 x Nv float64: the area-weighted average of the incident faces'
    normals (docs/conventions.md section 3). verts: 3 x Nv positions; faces: 3 x Nt vertex indices,
    counter-clockwise seen from outside. A vertex that no face uses gets (0, 0, 1)."""
    v = _course_verts("verts", verts)
    f = _course_faces("faces", faces, v.shape[1])
    return vertex_normals(v.T, f).T


# -- the course's framing ----------------------------------------------------------------------

#: The main API's camera arguments and the course's arguments they come from, so that the
#: camera's errors name the course's arguments.
COURSE_CAMERA_ARGS = {
    "target": "lookat",
    "width": "N",
    "height": "M",
    "sensor_width": "W",
    "sensor_height": "H",
    "fov_y": "focal, H",
    "fov_x": "focal, W",
}


def course_camera(focal, eye, lookat, up, M, N, H, W) -> Camera:
    """The main API's `Camera` for the course's pinhole: focal length `focal` and a W x H
    sensor (same units) seen by an M-row, N-column image. Rendering with it gives the
    course's picture mirrored left-right (docs/conventions.md section 4); `render_course_framed` undoes that.
    Its checks are `glphong.Camera`'s: eye and lookat differ, up is not along the view."""
    with _v.renamed(COURSE_CAMERA_ARGS):
        return Camera.pinhole(eye, lookat, up, focal, W, H, width=N, height=M)


#: The course dict's keys (docs/conventions.md section 7) and the `render_object` arguments that fill them,
#: so that `course_scene`'s errors name the arguments.
COURSE_KEY_ARGS = {
    "cam_eye": "eye",
    "cam_lookat": "lookat",
    "cam_up": "up",
    "vertex_colors": "vert_colors",
    "face_indices": "faces",
    "Ia": "light_amb",
    "light_positions": "lights",
    "light_intensities": "lights",
}


def course_scene(
    focal,
    eye,
    lookat,
    up,
    bg_color,
    M,
    N,
    H,
    W,
    verts,
    vert_colors,
    faces,
    mat: PhongMaterial,
    lights,
    light_amb,
) -> Scene:
    """The main API's `Scene` for `render_object`'s arguments (same names and layouts):
    `course_files.course_scene` of them as a course dict (docs/conventions.md section 7), so both read colours
    alike (uint8 as 0..255) and errors name the arguments. Beyond the dict: M and N must be
    integers, and light_amb and bg_color may be one number (grey)."""
    mat = _material(mat)
    lights = _lights(lights)
    data = {
        "verts": _course_verts("verts", verts),
        "vertex_colors": vert_colors,
        "face_indices": faces,
        "cam_eye": eye,
        "cam_lookat": lookat,
        "cam_up": up,
        "focal": focal,
        "W": W,
        "H": H,
        "M": _v.integer("M", M, low=1),
        "N": _v.integer("N", N, low=1),
        "ka": mat.ka,
        "kd": mat.kd,
        "ks": mat.ks,
        "n": mat.n,
        "light_positions": np.reshape([light.position for light in lights], (-1, 3)),
        "light_intensities": np.reshape([light.intensity for light in lights], (-1, 3)),
        "Ia": _v.vec3("light_amb", light_amb, nonnegative=True),
        "bg_color": _v.vec3("bg_color", bg_color, unit_range=True),
    }
    with _v.renamed(COURSE_KEY_ARGS):
        return _course_files.course_scene(data)


def render_course_framed(scene: Scene, shading: str = "phong", backend: str = "auto") -> np.ndarray:
    """Render a main-API `scene` as the course frames it: the main render mirrored
    left-right (docs/conventions.md section 4), (height, width, 3) float32, row 0 on top. Course pixel column
    j samples x = j + 0.5, which is main-API column width - 1 - j exactly."""
    from .renderer import render

    return np.ascontiguousarray(render(scene, shading, backend)[:, ::-1])


def render_object(
    shader: str,
    focal,
    eye,
    lookat,
    up,
    bg_color,
    M,
    N,
    H,
    W,
    verts,
    vert_colors,
    faces,
    mat: PhongMaterial,
    lights,
    light_amb,
    *,
    backend: str = "auto",
) -> np.ndarray:
    """Render an object with the course's camera and framing: M x N x 3 float32 in [0, 1],
    row 0 the top of the picture, mirrored left-right against the main API (docs/conventions.md section 4).

    shader: "gouraud" or "phong" ("flat" too); focal: focal length; eye, lookat, up: (3,)
    camera position, the point looked at and the up direction; bg_color: (3,) background
    RGB; M, N: image rows and columns; H, W: sensor height and width (units of `focal`);
    verts: 3 x Nv; vert_colors: 3 x Nv RGB in [0, 1] (None: grey); faces: 3 x Nt; mat:
    `PhongMaterial`; lights: list of `PointLight`; light_amb: (3,) ambient intensity.
    backend: "auto" (the GPU renderer: EGL, then OSMesa), "egl", "osmesa" or "cpu" (the
    oracle). Visibility by depth buffer; triangles crossing the border are clipped.
    """
    _v.choice("shader", shader, SHADERS)
    scene = course_scene(
        focal, eye, lookat, up, bg_color, M, N, H, W, verts, vert_colors, faces, mat, lights, light_amb
    )
    return render_course_framed(scene, shader, backend)


def project(verts, focal, eye, lookat, up, M, N, H, W) -> tuple[np.ndarray, np.ndarray]:
    """The course camera's projection: (vertsp, depth).

    vertsp: 2 x Nv pixel positions, row 0 the column coordinate x (to the right) and row 1
    the row coordinate y (down), both in pixels with pixel (i, j) centred at (j + 0.5,
    i + 0.5); depth: (Nv,) distance along the view direction (positive in front).

    The course's basis: cz = (lookat - eye)/|...|, cy = the unit part of `up` orthogonal to
    cz, cx = cy x cz; the sensor [-W/2, W/2] x [-H/2, H/2] spans the N x M image. The camera
    is checked as `course_camera` checks it (eye and lookat differ, up is not along the view).
    """
    v = _course_verts("verts", verts)
    camera = course_camera(focal, eye, lookat, up, M, N, H, W)  # validates every argument
    focal, W, H, M, N = float(focal), float(W), float(H), int(M), int(N)
    # look_at's rows are (right, up, -forward); the course's basis is cx = -right, cy = up,
    # cz = forward (cx = cy x cz).
    right, true_up, back = camera.view_matrix()[:3, :3]
    cx, cy, cz = -right, true_up, -back
    d = v - np.asarray(camera.eye)[:, None]
    depth = cz @ d
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = focal * (cx @ d) / depth
        ys = focal * (cy @ d) / depth
    return np.stack([(xs + W / 2) * (N / W), (H / 2 - ys) * (M / H)]), depth


# -- one triangle into an image (the course's shade_* functions, on the oracle's stages) ------


def _triangle_inputs(vertsp, vertsn, vertsc, bcoords, cam_pos, mat, lights, light_amb, X, vertsw, depths):
    p = _v.as_array("vertsp", vertsp, (2, 3))
    n = _v.as_array("vertsn", vertsn, (3, 3))
    c = _mesh._colors("vertsc", _v.as_array("vertsc", vertsc, (3, 3)).T, 3)  # a corner a row
    if not (
        isinstance(X, np.ndarray)
        and X.ndim == 3
        and X.shape[2] == 3
        and np.issubdtype(X.dtype, np.floating)
        and X.flags.writeable
    ):
        raise InvalidTypeError(f"X: expected a writable float image of shape (M, N, 3), got {describe(X)}")
    if vertsw is not None:
        points = _v.as_array("vertsw", vertsw, (3, 3)).T
    else:
        points = np.broadcast_to(_v.vec3("bcoords", bcoords), (3, 3))
    inv_w = None
    if depths is not None:
        d = _v.as_array("depths", depths, (3,))
        if np.any(d <= 0):
            raise InvalidValueError(
                f"depths: expected positive depths (in front of the camera), got {d.tolist()}"
            )
        inv_w = (1.0 / d)[None, :]
    mat = _material(mat)
    shade = dict(
        eye=_v.vec3("cam_pos", cam_pos),
        lights=_lights(lights),
        ka=mat.ka,
        kd=mat.kd,
        ks=mat.ks,
        shininess=mat.n,
        ambient=_v.vec3("light_amb", light_amb, nonnegative=True),
    )
    screen = np.concatenate([p.T, np.zeros((3, 1))], axis=1)[None]  # one triangle, depth unused
    return screen, inv_w, points, n.T, c, shade


def _fragments(X, screen, inv_w):
    from .cpu.raster import rasterize

    return rasterize(screen, X.shape[1], X.shape[0], inv_w)


def shade_gouraud(
    vertsp,
    vertsn,
    vertsc,
    bcoords,
    cam_pos,
    mat: PhongMaterial,
    lights,
    light_amb,
    X: np.ndarray,
    *,
    vertsw=None,
    depths=None,
) -> np.ndarray:
    """Shade one triangle into image `X` with Gouraud shading: light each vertex, then
    interpolate the lit colours over the triangle's pixels. Returns `X`, updated in place
    (the course's loop ``X = shade_gouraud(..., X)`` works; pass ``X.copy()`` to keep X).

    vertsp: 2 x 3 pixel positions of the corners, a corner a column, row 0 the x (column)
    coordinate to the right and row 1 the y (row) coordinate down, pixel (i, j) centred at
    (j + 0.5, i + 0.5) (as `project` gives them); vertsn: 3 x 3 corner normals; vertsc: 3 x 3
    corner colours in [0, 1]; bcoords: (3,) the triangle's centroid in world space; cam_pos:
    (3,) eye; mat, lights, light_amb as for `light`; X: (M, N, 3) float image.

    vertsw: 3 x 3 world positions of the corners: each vertex is lit at its own position.
    The course passes only `bcoords`, so without `vertsw` every corner is lit at the centroid
    (the course's definition, and the seed's defect). depths: (3,) the corners' depths along
    the view direction (`project`'s second result) for perspective-correct interpolation;
    without it the interpolation is affine in screen space. Pixels are the oracle's
    (`glphong.cpu.raster.rasterize`): the pixel-centre sampling and fill rule of the main
    renderers; no depth test within the call (one triangle).
    """
    screen, inv_w, points, normals, colors, shade = _triangle_inputs(
        vertsp, vertsn, vertsc, bcoords, cam_pos, mat, lights, light_amb, X, vertsw, depths
    )
    lit = phong_lighting(points, normals, colors, **shade)  # (3 corners, RGB)
    for frags in _fragments(X, screen, inv_w):
        X[frags.rows, frags.cols] = frags.bary @ lit
    return X


def shade_phong(
    vertsp,
    vertsn,
    vertsc,
    bcoords,
    cam_pos,
    mat: PhongMaterial,
    lights,
    light_amb,
    X: np.ndarray,
    *,
    vertsw=None,
    depths=None,
) -> np.ndarray:
    """Shade one triangle into image `X` with Phong shading: interpolate the normal, the
    colour and the world position to each pixel, renormalise the normal, and light the pixel
    there. Returns `X`, updated in place (as `shade_gouraud`; the arguments are the same).

    vertsw: 3 x 3 world positions of the corners; each pixel is lit at its own interpolated
    world position, as the main renderers do. Without it (the course passes only `bcoords`),
    every pixel is lit at the centroid `bcoords`: the course's definition, which makes the
    triangle edges show (the seed report's complaint). depths: (3,) corner depths for
    perspective-correct interpolation (see `shade_gouraud`).
    """
    screen, inv_w, points, normals, colors, shade = _triangle_inputs(
        vertsp, vertsn, vertsc, bcoords, cam_pos, mat, lights, light_amb, X, vertsw, depths
    )
    for frags in _fragments(X, screen, inv_w):
        b = frags.bary
        X[frags.rows, frags.cols] = phong_lighting(b @ points, b @ normals, b @ colors, **shade)
    return X
