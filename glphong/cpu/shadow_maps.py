"""The oracle's shadow maps (docs/conventions.md section 13, `glphong.shadows`): each shadowed
directional or spot light's map rasterised by the oracle's own rasteriser (`glphong.cpu.raster`,
the same texel-centre rule and 24-bit depth as a picture), and the lookup of points in it."""

from __future__ import annotations

import numpy as np

from ..shadows import (
    DEPTH_BIAS,
    NORMAL_OFFSET,
    SHADOW_MAP_SIZE,
    MapFit,
    fit_map,
    shadowed_lights,
    world_corners,
)
from .clip import clip_triangles, transform, viewport
from .raster import DEPTH_MAX, rasterize, resolve_depth


class ShadowMap:
    """One light's map: `fit` (`glphong.shadows.MapFit`, for eye-relative points) and `depth`
    (size * size 24-bit integers, row 0 the map's top)."""

    def __init__(self, fit: MapFit, depth: np.ndarray, size: int):
        self.fit, self.depth, self.size = fit, depth, size

    def visibility(self, points: np.ndarray, normals: np.ndarray, to_light: np.ndarray) -> np.ndarray:
        """(P,) 1 where the points are lit by the light, 0 where in shadow (the rule of
        `glphong.shadows`)."""
        fit = self.fit
        texel = np.full(len(points), fit.texel)
        if fit.perspective:
            texel = texel * ((points - fit.origin) @ fit.axis)
        side = np.where(np.einsum("ij,ij->i", normals, to_light) < 0, -1.0, 1.0)
        moved = points + texel[:, None] * (NORMAL_OFFSET * side[:, None] * normals + DEPTH_BIAS * to_light)
        q = moved @ fit.matrix[:, :3].T + fit.matrix[:, 3]
        ahead = q[:, 3] > 0
        w = np.where(ahead, q[:, 3], 1.0)
        ndc = q[:, :3] / w[:, None]
        s = self.size
        col = np.floor((ndc[:, 0] + 1.0) * (0.5 * s))
        row_up = np.floor((ndc[:, 1] + 1.0) * (0.5 * s))
        inside = ahead & (col >= 0) & (col < s) & (row_up >= 0) & (row_up < s)
        index = np.where(inside, (s - 1 - row_up) * s + col, 0).astype(np.int64)
        stored = self.depth[index] / DEPTH_MAX
        return np.where(inside & ((ndc[:, 2] + 1.0) * 0.5 > stored), 0.0, 1.0)


def shadow_maps(
    scene, points: np.ndarray, faces: np.ndarray, face_object: np.ndarray, eye: np.ndarray, lights
):
    """{index into `lights`: ShadowMap} of each shadowed directional or spot light. points:
    (V, 3) eye-relative world positions; faces (F, 3) into them; face_object (F,) each face's
    object; lights: in world space (spot positions as they are)."""
    wanted = {id(x) for x in shadowed_lights(lights)}
    shadowed = [k for k, light in enumerate(lights) if id(light) in wanted]
    if not shadowed:
        return {}
    casts = np.array([o.casts_shadow for o in scene.objects])
    casters = faces[casts[face_object]]
    corners = world_corners(scene.objects)
    size = SHADOW_MAP_SIZE
    maps = {}
    for k in shadowed:
        fit = fit_map(lights[k], corners, size).relative_to(eye)
        depth = np.full(size * size, DEPTH_MAX, np.int64)
        if len(casters):
            pieces = clip_triangles(transform(points, fit.matrix)[casters])
            screen, inv_w = viewport(pieces.clip, size, size)
            depth = resolve_depth(rasterize(screen, size, size, inv_w), size, size).depth
        maps[k] = ShadowMap(fit, depth, size)
    return maps
