"""The oracle's shadow maps (docs/conventions.md section 13, `glphong.shadows`): each shadowed
directional or spot light's map, and each shadowed point light's cube of six, rasterised by the
oracle's own rasteriser (`glphong.cpu.raster`, the same texel-centre rule and 24-bit depth as a
picture), and the lookup of points in them."""

from __future__ import annotations

import numpy as np

from ..shadows import (
    DEPTH_BIAS,
    NORMAL_OFFSET,
    MapFit,
    fit_maps,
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
        return self.test(_moved(points, normals, to_light, texel))

    def test(self, moved: np.ndarray, clamp: bool = False) -> np.ndarray:
        """(P,) 0 where the (already offset) points lie behind the map's depth, else 1; off
        the map: lit, or (`clamp`, a cube's face) the nearest edge texel."""
        fit = self.fit
        q = moved @ fit.matrix[:, :3].T + fit.matrix[:, 3]
        ahead = q[:, 3] > 0
        w = np.where(ahead, q[:, 3], 1.0)
        ndc = q[:, :3] / w[:, None]
        s = self.size
        col = np.floor((ndc[:, 0] + 1.0) * (0.5 * s))
        row_up = np.floor((ndc[:, 1] + 1.0) * (0.5 * s))
        if clamp:
            col, row_up = np.clip(col, 0, s - 1), np.clip(row_up, 0, s - 1)
        inside = ahead & (col >= 0) & (col < s) & (row_up >= 0) & (row_up < s)
        index = np.where(inside, (s - 1 - row_up) * s + col, 0).astype(np.int64)
        stored = self.depth[index] / DEPTH_MAX
        return np.where(inside & ((ndc[:, 2] + 1.0) * 0.5 > stored), 0.0, 1.0)


def _moved(points, normals, to_light, texel) -> np.ndarray:
    """The points moved by the bias of `glphong.shadows`: texel(p) (NORMAL_OFFSET n + DEPTH_BIAS L)."""
    side = np.where(np.einsum("ij,ij->i", normals, to_light) < 0, -1.0, 1.0)
    return points + texel[:, None] * (NORMAL_OFFSET * side[:, None] * normals + DEPTH_BIAS * to_light)


def cube_face(offset: np.ndarray) -> np.ndarray:
    """(P,) the cube face (`glphong.shadows.CUBE_FACES`) that offsets (P, 3) from a point light
    fall in: the largest component's axis (x before y before z on a tie), + before -."""
    a = np.abs(offset)
    x = (a[:, 0] >= a[:, 1]) & (a[:, 0] >= a[:, 2])
    y = ~x & (a[:, 1] >= a[:, 2])
    axis = np.where(x, 0, np.where(y, 1, 2))
    positive = offset[np.arange(len(offset)), axis] > 0
    return 2 * axis + np.where(positive, 0, 1)


class CubeMap:
    """A point light's six maps (`faces`, ShadowMaps in CUBE_FACES order) and its position."""

    def __init__(self, faces: list, origin: np.ndarray, size: int):
        self.faces, self.origin, self.size = faces, origin, size

    def visibility(self, points: np.ndarray, normals: np.ndarray, to_light: np.ndarray) -> np.ndarray:
        texel = (2.0 / self.size) * np.abs(points - self.origin).max(axis=1)
        moved = _moved(points, normals, to_light, texel)
        face = cube_face(moved - self.origin)
        out = np.ones(len(points))
        for f, shadow_map in enumerate(self.faces):
            idx = np.flatnonzero(face == f)
            if len(idx):
                out[idx] = shadow_map.test(moved[idx], clamp=True)
        return out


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
    size = scene.shadow_map_size
    maps: dict[int, ShadowMap | CubeMap] = {}
    for k in shadowed:
        found = []
        for fit in fit_maps(lights[k], corners, size):
            fit = fit.relative_to(eye)
            depth = np.full(size * size, DEPTH_MAX, np.int64)
            if len(casters):
                pieces = clip_triangles(transform(points, fit.matrix)[casters])
                screen, inv_w = viewport(pieces.clip, size, size)
                # The GPU draws a map unflipped: its first row is GL's y = 0 (raster.py).
                fragments = rasterize(screen, size, size, inv_w, fill_rule="bottom-left")
                depth = resolve_depth(fragments, size, size).depth
            found.append(ShadowMap(fit, depth, size))
        if hasattr(lights[k], "direction"):
            maps[k] = found[0]
        else:
            maps[k] = CubeMap(found, np.asarray(lights[k].position, dtype=np.float64) - eye, size)
    return maps
