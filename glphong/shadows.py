"""Shadow maps of directional and spot lights (docs/conventions.md section 13), the part both
renderers share: where a light's map lies and its bias, so that the GPU and the oracle rasterise
the same map and look it up the same way.

A directional light's map is orthographic, along the light: its x and y span the box of every
object's world bounds (casters and receivers, every object receiving) seen from the light, its
depth runs from the box's nearest point to its farthest along `direction`. A spot light's map
is a perspective view from its position along its axis over the outer cone (and a margin), its
depth range fitted to the same boxes. Each map is `SHADOW_MAP_SIZE` texels a side, a 24-bit
depth buffer of the casting objects' triangles drawn at texel centres (the rasteriser's own
rule, as for a picture). A point `p` with normal `N` and unit vector `L` towards the light is
in shadow where

    q = M (p + texel(p) * (NORMAL_OFFSET * n + DEPTH_BIAS * L)),  n = N turned towards L,
    depth(q / q.w) > map[texel of q / q.w]

`texel(p)` being the size of a map texel in world units at p (for a spot light it grows with
the distance along the axis); a point outside the map, or behind a spot light, is lit. The map
depends on the light and the objects only, never on the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import bounds as bounds_rule

#: Texels on a side of each shadow map, by default (`Scene.shadow_map_size`), and at most.
SHADOW_MAP_SIZE = 1024
MAX_SHADOW_MAP_SIZE = 8192
#: The normal offset and the depth bias, in texels (world units: times the texel's size).
NORMAL_OFFSET = 1.5
DEPTH_BIAS = 1.5
#: Shadow maps in one frame, at most (a point light takes six), laid out in the GPU's atlas in
#: rows of ATLAS_COLUMNS (one point light's cube a row).
MAX_SHADOW_MAPS = 24
ATLAS_COLUMNS = 6
#: A spot light's map covers its outer cone and this much more (degrees, half-angle).
SPOT_MARGIN = 1.0


@dataclass(frozen=True)
class MapFit:
    """Where one light's map lies: `matrix`, world -> clip (4x4); `texel`, the texel's size in
    world units (directional) or per unit of distance along `axis` from `origin` (spot:
    `perspective`)."""

    matrix: np.ndarray
    texel: float
    perspective: bool = False
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def relative_to(self, point) -> MapFit:
        """The same map for coordinates relative to `point` (the eye, or a plan's centre)."""
        shift = np.eye(4)
        shift[:3, 3] = point
        return MapFit(self.matrix @ shift, self.texel, self.perspective, self.origin - point, self.axis)


def _basis(d: np.ndarray) -> np.ndarray:
    helper = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, d)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(d, u), d])


def fit_map(light, corners: np.ndarray, size: int = SHADOW_MAP_SIZE) -> MapFit:
    """The map of a shadowed directional or spot light, fitted to `corners` (K, 3) world points
    (the objects' boxes)."""
    d = np.asarray(light.direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    axes = _basis(d)
    if not hasattr(light, "outer_cone"):
        coords = np.asarray(corners, dtype=np.float64) @ axes.T
        lo, hi = coords.min(0), coords.max(0)
        extent = np.maximum(hi - lo, 1e-9)
        across = float(max(extent[0], extent[1]))
        margin = np.array([across, across, float(extent[2])]) * 0.02
        lo, hi = lo - margin, hi + margin
        extent = hi - lo
        m = np.eye(4)
        m[:3, :3] = axes * (2.0 / extent)[:, None]
        m[:3, 3] = -2.0 * lo / extent - 1.0
        return MapFit(m, float(max(extent[0], extent[1])) / size)
    origin = np.asarray(light.position, dtype=np.float64)
    depth = (np.asarray(corners, dtype=np.float64) - origin) @ d
    far = max(float(depth.max()) * 1.02, 1e-6)
    near = max(float(depth.min()) * 0.98, far * 1e-3)
    half = math.radians(min(float(light.outer_cone) + SPOT_MARGIN, 89.0))
    scale = 1.0 / math.tan(half)
    return MapFit(_perspective(origin, d, axes[1], scale, near, far), 2.0 / (scale * size), True, origin, d)


#: A point light's cube: each face's axis (the way it looks) and its up direction, in the order
#: of the face index both renderers compute: +x, -x, +y, -y, +z, -z.
CUBE_FACES = (
    ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),
    ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
)


def _perspective(origin, axis, up, scale: float, near: float, far: float) -> np.ndarray:
    right = np.cross(axis, up)
    right /= np.linalg.norm(right)
    view = np.eye(4)
    view[:3, :3] = np.stack([right, np.cross(right, axis), -axis])
    view[:3, 3] = -view[:3, :3] @ origin
    proj = np.zeros((4, 4))
    proj[0, 0] = proj[1, 1] = scale
    proj[2, 2] = -(far + near) / (far - near)
    proj[2, 3] = -2.0 * far * near / (far - near)
    proj[3, 2] = -1.0
    return proj @ view


def fit_maps(light, corners: np.ndarray, size: int = SHADOW_MAP_SIZE) -> list[MapFit]:
    """The maps of a shadowed light: one for a directional or spot light (`fit_map`); for a
    point light the six faces of its cube (`CUBE_FACES`), each a 90-degree perspective view
    whose depth range is fitted to `corners`."""
    if hasattr(light, "direction"):
        return [fit_map(light, corners, size)]
    origin = np.asarray(light.position, dtype=np.float64)
    offsets = np.asarray(corners, dtype=np.float64) - origin
    fits = []
    for axis, up in CUBE_FACES:
        a = np.asarray(axis)
        far = max(float((offsets @ a).max()) * 1.02, 1e-6)
        near = far * 1e-3
        matrix = _perspective(origin, a, np.asarray(up), 1.0, near, far)
        fits.append(MapFit(matrix, 2.0 / size, True, origin, a))
    return fits


def world_corners(objects) -> np.ndarray:
    """(8 n, 3) the corners of every object's world box (`glphong.bounds.object_boxes`: the
    one bounds rule, the placements of a mesh boxed together)."""
    boxes = bounds_rule.object_boxes(objects)  # (n, 2, 3)
    pick = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
    return boxes[:, pick, [0, 1, 2]].reshape(-1, 3)


def shadow_key(light) -> bytes:
    """What a light's map depends on, of the light (with the objects, the map's whole key)."""
    parts = [np.asarray(getattr(light, "direction", np.zeros(3)), dtype=np.float64)]
    if hasattr(light, "position"):
        parts += [np.asarray(light.position, dtype=np.float64), np.array([getattr(light, "outer_cone", 0.0)])]
    return np.concatenate(parts).tobytes()


def shadowed_lights(lights) -> list:
    """The lights with maps, in the order of their maps: shadowed directional lights, then
    shadowed spot lights, then shadowed point lights (six maps each), each kind in the scene's
    order (as the GPU packs them)."""
    shadowed = [x for x in lights if getattr(x, "shadow", False)]
    suns = [x for x in shadowed if not hasattr(x, "position")]
    spots = [x for x in shadowed if hasattr(x, "outer_cone")]
    points = [x for x in shadowed if hasattr(x, "position") and not hasattr(x, "outer_cone")]
    return suns + spots + points
