"""Fragment stages of the CPU oracle: attribute interpolation and shading (CONVENTIONS 1, 2).

Deferred: these run once per visible pixel, after the depth resolve. Lighting is
`glphong.lighting.phong_lighting`, the one NumPy copy of the formula.
"""

from __future__ import annotations

import numpy as np

from ..lighting import phong_lighting
from ..scene import Scene


def interpolate(values: np.ndarray, faces: np.ndarray, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Per-vertex `values` (V, C) blended at K points: triangle `tri` (K,) of `faces` (F, 3)
    with corner weights `bary` (K, 3). Returns (K, C) float64."""
    return np.einsum("kj,kjc->kc", bary, np.asarray(values, dtype=np.float64)[faces[tri]])


def _light(scene: Scene, points, normals, colors) -> np.ndarray:
    mat = scene.material
    return phong_lighting(points, normals, colors, scene.camera.eye, scene.lights, mat.ka,
                          mat.kd, mat.ks, mat.shininess, scene.ambient)


def shade_phong(scene: Scene, faces, tri, bary) -> np.ndarray:
    """Position, normal and colour interpolated, lit per fragment (normal renormalised)."""
    mesh = scene.mesh
    return _light(scene, interpolate(mesh.vertices, faces, tri, bary),
                  interpolate(mesh.normals, faces, tri, bary),
                  interpolate(scene.surface_colors(), faces, tri, bary))


def shade_flat(scene: Scene, faces, tri, bary, normals) -> np.ndarray:
    """The face's geometric normal, lit at the fragment's own position and colour.
    normals: (F, 3) face normals of `faces` (`glphong.normals.face_normals`, any length),
    computed once per frame."""
    mesh = scene.mesh
    return _light(scene, interpolate(mesh.vertices, faces, tri, bary), normals[tri],
                  interpolate(scene.surface_colors(), faces, tri, bary))


def light_vertices(scene: Scene, faces, tri) -> np.ndarray:
    """(V, 3) colour lit at each vertex that a triangle in `tri` uses (others left 0)."""
    mesh = scene.mesh
    # Masks, not np.unique: no sort of the ~3 indices per visible pixel.
    visible = np.zeros(len(faces), bool)
    visible[tri] = True
    used = np.zeros(len(mesh.vertices), bool)
    used[faces[visible]] = True
    lit = np.zeros((len(mesh.vertices), 3))
    lit[used] = _light(scene, mesh.vertices[used], mesh.normals[used],
                       np.asarray(scene.surface_colors())[used])
    return lit


def shade_gouraud(scene: Scene, faces, tri, bary, lit) -> np.ndarray:
    """Colour lit at the vertices, interpolated. lit: (V, 3), from `light_vertices`, once per
    frame for all the visible triangles (not once per batch of pixels)."""
    return interpolate(lit, faces, tri, bary)
