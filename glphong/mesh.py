"""The triangle mesh of the scene model: `Mesh` (vertices, faces, colours, uv, normals and
tangents computed when first asked for, its bounds), `as_mesh` for a ``trimesh.Trimesh``,
and the checks of faces and colours that the course files use too (docs/conventions.md
sections 3 and 9)."""

from __future__ import annotations

import numpy as np

from . import bounds as bounds_rule
from . import validate as _v
from .errors import InvalidTypeError, InvalidValueError, describe
from .face_colors import split_face_colors
from .normals import split_sharp_edges, vertex_normals, vertex_tangents
from .value_types import _frozen


class Mesh:
    """A triangle mesh.

    vertices: (V, 3) world positions. faces: (F, 3) vertex indices, counter-clockwise seen
    from outside. colors: optional (V, 3) RGB in [0, 1] (uint8 is read as 0..255). normals:
    optional (V, 3) vertex normals; computed with `vertex_normals` (lazily, cached) when absent.
    uv: optional (V, 2) texture coordinates, origin at the texture's bottom-left corner, v up
    (docs/conventions.md section 10). tangents: optional (V, 4), a unit direction of +u and
    in w the sign of +v against cross(normal, tangent) (glTF's TANGENT; section 14), with uv
    only; computed from the uv when absent. crease_angle: optional, degrees in [0, 180]: where faces meet
    at more than this angle the vertex is split (`glphong.normals.split_sharp_edges`), so the Mesh holds more
    vertices, its faces re-indexed, colours and uv carried along, and the edge shades hard; None
    (the default) keeps one smooth normal a vertex (docs/conventions.md section 3). Not with `normals`.
    The arrays are copied and made read-only, so a Mesh never changes after it is built.
    Vertices are in the mesh's own space; an `Object` places it in the world.
    """

    __slots__ = (
        "vertices",
        "faces",
        "colors",
        "uv",
        "crease_angle",
        "_normals",
        "_tangents",
        "_bounds",
        "_used",
        "__weakref__",
    )

    def __init__(self, vertices, faces, colors=None, normals=None, uv=None, crease_angle=None, tangents=None):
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
        if tangents is not None:
            if uv is None:
                raise InvalidValueError("tangents: expected None for a mesh without uv (they follow +u)")
            tangents = _v.as_array("tangents", tangents, (len(verts), 4))
            length = np.linalg.norm(tangents[:, :3], axis=1)
            if np.any(length == 0):
                raise InvalidValueError("tangents: expected non-zero (x, y, z) in every row")
            tangents = np.concatenate(
                [tangents[:, :3] / length[:, None], np.where(tangents[:, 3:] < 0, -1.0, 1.0)], axis=1
            )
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
            tangents = None if tangents is None else tangents[source]
        self.crease_angle = crease_angle
        self.vertices = _frozen(verts)
        self.faces = _frozen(faces)
        self.colors = None if colors is None else _frozen(colors)
        self.uv = None if uv is None else _frozen(uv)
        self._normals = None if normals is None else _frozen(normals)
        self._tangents = None if tangents is None else _frozen(tangents)
        self._bounds = None
        self._used = None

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
    def used_points(self) -> np.ndarray:
        """(K, 3): the vertices the faces use (`glphong.bounds`: what the mesh occupies)."""
        if self._used is None:
            self._used = _frozen(bounds_rule.used_points(self.vertices, self.faces))
        return self._used

    @property
    def tangents(self) -> np.ndarray | None:
        """(V, 4) unit tangents along +u, w the sign of +v against cross(N, T) (given, or from
        the uv gradients, lazily, cached: `glphong.normals.vertex_tangents`); None without uv.
        Normal maps use them (docs/conventions.md section 14)."""
        if self._tangents is None and self.uv is not None:
            self._tangents = _frozen(vertex_tangents(self.vertices, self.faces, self.uv, self.normals))
        return self._tangents

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3): the minimum and maximum corner of the box around the vertices the faces use
        (a vertex no face uses is never drawn, so it is not counted)."""
        if self._bounds is None:
            self._bounds = _frozen(bounds_rule.box(self.used_points))
        return self._bounds

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre, radius) of the sphere around `bounds` (`glphong.bounds.sphere`)."""
        return bounds_rule.sphere(self.bounds)

    def __repr__(self) -> str:
        crease = "" if self.crease_angle is None else f", crease_angle={self.crease_angle:g}"
        return (
            f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces, "
            f"colors={'yes' if self.colors is not None else 'no'}, "
            f"uv={'yes' if self.uv is not None else 'no'}{crease})"
        )


def _is_trimesh(value) -> bool:
    return type(value).__name__ == "Trimesh" and type(value).__module__.startswith("trimesh")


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
