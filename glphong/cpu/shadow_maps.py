"""The oracle's shadow maps (docs/conventions.md section 13, `glphong.shadows`): each shadowed
directional light's map rasterised by the oracle's own rasteriser (`glphong.cpu.raster`, the
same texel-centre rule and 24-bit depth as a picture), and the lookup of points in it."""

from __future__ import annotations

import numpy as np

from ..shadows import DEPTH_BIAS, NORMAL_OFFSET, SHADOW_MAP_SIZE, directional_shadow_matrix, world_corners
from .clip import clip_triangles, transform, viewport
from .raster import DEPTH_MAX, rasterize, resolve_depth


class ShadowMap:
    """One light's map: `matrix` (eye-relative world -> map, 4x4), `texel` (world units),
    `depth_range` (world units), `depth` (size * size 24-bit integers, row 0 the map's top)."""

    def __init__(self, matrix: np.ndarray, texel: float, depth_range: float, depth: np.ndarray, size: int):
        self.matrix, self.texel, self.depth_range, self.depth, self.size = (
            matrix,
            texel,
            depth_range,
            depth,
            size,
        )

    def visibility(self, points: np.ndarray, normals: np.ndarray, to_light: np.ndarray) -> np.ndarray:
        """(P,) 1 where the points are lit by the light, 0 where in shadow (the rule of
        `glphong.shadows`)."""
        side = np.where(np.einsum("ij,ij->i", normals, to_light) < 0, -1.0, 1.0)
        moved = points + (NORMAL_OFFSET * self.texel) * side[:, None] * normals
        q = moved @ self.matrix[:3, :3].T + self.matrix[:3, 3]
        s = self.size
        col = np.floor((q[:, 0] + 1.0) * 0.5 * s)
        row_up = np.floor((q[:, 1] + 1.0) * 0.5 * s)
        inside = (col >= 0) & (col < s) & (row_up >= 0) & (row_up < s)
        index = np.where(inside, (s - 1 - row_up) * s + col, 0).astype(np.int64)
        stored = self.depth[index] / DEPTH_MAX
        z = (q[:, 2] + 1.0) * 0.5 - DEPTH_BIAS * self.texel / self.depth_range
        return np.where(inside & (z > stored), 0.0, 1.0)


def shadow_maps(
    scene, points: np.ndarray, faces: np.ndarray, face_object: np.ndarray, eye: np.ndarray, lights
):
    """{index into `lights`: ShadowMap} of each shadowed directional light. points: (V, 3)
    eye-relative world positions; faces (F, 3) into them; face_object (F,) each face's object."""
    shadowed = [k for k, light in enumerate(lights) if getattr(light, "shadow", False)]
    if not shadowed:
        return {}
    casts = np.array([o.casts_shadow for o in scene.objects])
    casters = faces[casts[face_object]]
    corners = world_corners(scene.objects)
    to_world = np.eye(4)
    to_world[:3, 3] = eye
    size = SHADOW_MAP_SIZE
    maps = {}
    for k in shadowed:
        m, texel, depth_range = directional_shadow_matrix(lights[k].direction, corners, size)
        m = m @ to_world  # eye-relative points
        depth = np.full(size * size, DEPTH_MAX, np.int64)
        if len(casters):
            pieces = clip_triangles(transform(points, m)[casters])
            screen, inv_w = viewport(pieces.clip, size, size)
            depth = resolve_depth(rasterize(screen, size, size, inv_w), size, size).depth
        maps[k] = ShadowMap(m, texel, depth_range, depth, size)
    return maps
