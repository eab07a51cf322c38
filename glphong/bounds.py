"""The one bounds rule (docs/conventions.md section 4): what a mesh, an object or a scene occupies
is the box of the vertices its faces use, transformed exactly into the world (a vertex no face
uses is never drawn, so it is never framed, clipped or counted), and its sphere is the one
around that box. Render, batch views, clip ranges, the tweak page's sliders and the depth
scale all read it; `framing_distance` is the one distance that fits such a sphere in a view.

Boxes are cached where they are asked for: a mesh keeps its used vertices and its box, an
object its world box, so a scene that differs only in its camera costs nothing again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Points transformed at once when boxing many placements of a mesh (bounds the temporaries
#: to about 100 MB).
_CHUNK_POINTS = 1 << 22
#: Room left around the sphere by `framing_distance`: 5% more than the tightest fit.
FRAMING_MARGIN = 1.05


def used_points(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The rows of `vertices` that `faces` use (all of them, in order, when every one is)."""
    used = np.zeros(len(vertices), bool)
    used[np.asarray(faces).ravel()] = True
    return vertices if used.all() else vertices[used]


def box(points: np.ndarray) -> np.ndarray:
    """(2, 3) float64: the minimum and the maximum corner of `points` (N, 3)."""
    return np.stack([points.min(0), points.max(0)]).astype(np.float64, copy=False)


def world_boxes(points: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """(n, 2, 3): the box of `points` (mesh space, (k, 3)) under each of `transforms` (n, 4, 4),
    exactly (the transformed points, not the transformed corners of their box)."""
    transforms = np.asarray(transforms, dtype=np.float64).reshape(-1, 4, 4)
    n, k = len(transforms), len(points)
    out = np.empty((n, 2, 3))
    step = max(1, _CHUNK_POINTS // max(k, 1))
    for a in range(0, n, step):
        m = transforms[a : a + step]
        world = np.einsum("nij,kj->nki", m[:, :3, :3], points) + m[:, None, :3, 3]
        out[a : a + step, 0] = world.min(axis=1)
        out[a : a + step, 1] = world.max(axis=1)
    return out


def union(boxes: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    """(2, 3): the box around (n, 2, 3) `boxes`."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 2, 3)
    return np.stack([boxes[:, 0].min(0), boxes[:, 1].max(0)])


def sphere(bounds: np.ndarray) -> tuple[np.ndarray, float]:
    """(centre, radius) of the sphere around the box `bounds` (2, 3). The radius is at least a
    relative 1e-9 of the centre's distance from the origin, so that a mesh of any scale (or far
    from the origin) frames and clips alike; a single point at the origin gets radius 1."""
    lo, hi = np.asarray(bounds[0], np.float64), np.asarray(bounds[1], np.float64)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo) / 2)
    floor = 1e-9 * float(np.abs(centre).max())
    if radius <= floor:
        radius = floor if floor > 0 else 1.0
    return centre, radius


def framing_distance(radius: float, fov_y: float, width: int, height: int) -> float:
    """How far from its centre a sphere of `radius` must be to fit the narrower of the two
    fields of view of a `width` x `height` image with vertical field of view `fov_y` (degrees),
    with `FRAMING_MARGIN` to spare."""
    half_y = math.radians(fov_y) / 2
    half_x = math.atan(math.tan(half_y) * width / height)
    return radius / math.sin(min(half_x, half_y)) * FRAMING_MARGIN


def object_boxes(objects: Sequence) -> np.ndarray:
    """(n, 2, 3): each `Object`'s world box (`world_boxes` of its mesh's used vertices under its
    transform), kept on the object once computed; the placements of one mesh are boxed
    together."""
    out = np.empty((len(objects), 2, 3))
    todo: dict[int, list[int]] = {}
    for i, obj in enumerate(objects):
        cached = obj.__dict__.get("_world_bounds")
        if cached is None:
            todo.setdefault(id(obj.mesh), []).append(i)
        else:
            out[i] = cached
    for members in todo.values():
        mesh = objects[members[0]].mesh
        boxes = world_boxes(mesh.used_points, np.stack([objects[i].transform for i in members]))
        for i, b in zip(members, boxes):
            b.flags.writeable = False
            object.__setattr__(objects[i], "_world_bounds", b)
            out[i] = b
    return out
