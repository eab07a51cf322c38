"""Shadow maps of directional lights (docs/conventions.md section 13), the part both renderers
share: where a light's map lies and its bias, so that the GPU and the oracle rasterise the same
map and look it up the same way.

A directional light's map is orthographic, along the light: its x and y span the box of every
object's world bounds (casters and receivers, every object receiving) seen from the light, its
depth runs from the box's nearest point to its farthest along `direction`. The map is
`SHADOW_MAP_SIZE` texels a side, a 24-bit depth buffer of the casting objects' triangles drawn
at texel centres (the rasteriser's own rule, as for a picture). A point `p` with normal `N` is
in shadow where

    q = M (p + NORMAL_OFFSET * texel * n),  n = N turned towards the light (sign of N.L),
    depth(q) - DEPTH_BIAS * texel / depth_range > map[texel of q]

`texel` being the map's texel size in world units; a point outside the map is lit. The map
depends on the light and the objects only, never on the camera.
"""

from __future__ import annotations

import numpy as np

#: Texels on a side of each shadow map.
SHADOW_MAP_SIZE = 1024
#: The normal offset and the depth bias, in texels (world units: times the texel's size).
NORMAL_OFFSET = 1.5
DEPTH_BIAS = 1.5
#: Shadow-casting lights in one frame, at most.
MAX_SHADOW_MAPS = 8


def directional_shadow_matrix(direction, corners: np.ndarray, size: int = SHADOW_MAP_SIZE):
    """(M, texel, depth_range): the 4x4 world -> map matrix of a directional light travelling
    along `direction` (unit), fitted to `corners` (K, 3) world points, taking them into
    [-1, 1]^3 (x, y across the map, z along the light, -1 nearest it); the size of a texel in
    world units; and the depth range in world units."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    helper = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, d)
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    axes = np.stack([u, v, d])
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
    texel = float(max(extent[0], extent[1])) / size
    return m, texel, float(extent[2])


def world_corners(objects) -> np.ndarray:
    """(8 n, 3) the corners of every object's world box."""
    return np.concatenate([_box(o.world_bounds()) for o in objects])


def _box(bounds: np.ndarray) -> np.ndarray:
    lo, hi = bounds
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def shadow_key(light) -> bytes:
    """What a light's map depends on, of the light (with the objects, the map's whole key)."""
    return np.asarray(light.direction, dtype=np.float64).tobytes()
