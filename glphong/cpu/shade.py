"""Fragment stages of the CPU oracle: attribute interpolation and shading (docs/conventions.md
sections 1, 2, 9, 10).

Deferred: these run once per visible pixel, after the depth resolve. Lighting is
`glphong.lighting.phong_lighting`, the one NumPy copy of the formula. Positions are in world
axes relative to the eye (as on the GPU), in float64.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..lighting import facing_normals, phong_lighting
from ..normals import face_normals
from ..scene import DirectionalLight, Material, Scene
from .shadow_maps import shadow_maps
from .texture import sample_bilinear


def interpolate(values: np.ndarray, faces: np.ndarray, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Per-vertex `values` (V, C) blended at K points: triangle `tri` (K,) of `faces` (F, 3)
    with corner weights `bary` (K, 3). Returns (K, C) float64."""
    return np.einsum("kj,kjc->kc", bary, np.asarray(values, dtype=np.float64)[faces[tri]])


class SceneGeometry:
    """Every object of a scene with its vertices in world axes relative to the eye, all
    objects concatenated (float64): points (V, 3), unit world normals (V, 3), base colours
    (V, 3), uv (V, 2; 0 where a mesh has none), faces (F, 3) into them, and per face its
    object index and whether it is drawn in flat mode (it has a normal). Objects whose
    materials are equal (Material compares by value, its texture by identity) are lit as one
    group: `groups` lists (material, object indices)."""

    def __init__(self, scene: Scene):
        cam = scene.camera
        eye = np.asarray(cam.eye, dtype=np.float64)
        points, normals, colors, uv, faces, face_object, flat_drawn, handed = [], [], [], [], [], [], [], []
        start = 0
        groups: dict[Material, tuple[Material, list[int]]] = {}
        has_normal: dict[int, np.ndarray] = {}  # per mesh: its faces that have a normal
        for k, obj in enumerate(scene.objects):
            mesh, m = obj.mesh, np.asarray(obj.transform)
            points.append(mesh.vertices @ m[:3, :3].T + (m[:3, 3] - eye))
            n = mesh.normals @ obj.normal_matrix.T
            normals.append(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300))
            colors.append(
                np.broadcast_to(obj.material.color, mesh.vertices.shape)
                if mesh.colors is None
                else mesh.colors
            )
            uv.append(np.zeros((len(mesh.vertices), 2)) if mesh.uv is None else mesh.uv)
            faces.append(mesh.faces + start)
            face_object.append(np.full(len(mesh.faces), k, np.int64))
            drawn = has_normal.get(id(mesh))
            if drawn is None:
                drawn = has_normal[id(mesh)] = np.any(face_normals(mesh.vertices, mesh.faces) != 0, axis=1)
            flat_drawn.append(drawn)
            handed.append(1.0 if np.linalg.det(m[:3, :3]) > 0 else -1.0)
            start += len(mesh.vertices)
            groups.setdefault(obj.material, (obj.material, []))[1].append(k)
        self.scene = scene
        self.points = np.concatenate(points)
        self.normals = np.concatenate(normals)
        self.colors = np.concatenate(colors)
        self.uv = np.concatenate(uv)
        self.faces = np.concatenate(faces)
        self.face_object = np.concatenate(face_object)
        self.flat_drawn = np.concatenate(flat_drawn)
        self.handedness = np.array(handed)
        self.has_uv = np.array([o.mesh.uv is not None for o in scene.objects])
        self.groups = list(groups.values())
        self.object_group = np.zeros(len(scene.objects), np.int64)
        for g, (_, members) in enumerate(self.groups):
            self.object_group[members] = g
        # Lights and the view in the same eye-relative frame.
        self.lights = tuple(
            light
            if isinstance(light, DirectionalLight)
            else dataclasses.replace(light, position=tuple(np.asarray(light.position) - eye))
            for light in scene.world_lights()
        )
        self.shadow_maps = shadow_maps(
            scene, self.points, self.faces, self.face_object, eye, scene.world_lights()
        )
        self.view_dir = -cam.forward if cam.orthographic else None
        view = cam.view_matrix()
        view[:3, 3] = 0.0  # rotation only: the points are relative to the eye already
        near, far = scene.clip_range()
        self.view_projection = cam.projection_matrix(near, far) @ view

    def face_planes(self, tri: np.ndarray) -> np.ndarray:
        """(K, 3) normals of the planes of faces `tri` (unnormalised; sign as wound in the world)."""
        p = self.points[self.faces[tri]]
        return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])

    def flat_normals(self, tri: np.ndarray) -> np.ndarray:
        """(K, 3) geometric normals of faces `tri` as normals transform (docs/conventions.md
        section 9): the world cross product, reversed under a mirror."""
        return self.face_planes(tri) * self.handedness[self.face_object[tri]][:, None]

    def texels(self, material: Material, tri: np.ndarray, bary: np.ndarray) -> np.ndarray | None:
        """(K, 3) texel colours at the points, or None where the material has no texture (a
        mesh without uv is drawn untextured)."""
        tex = material.texture
        if tex is None:
            return None
        values = sample_bilinear(tex.texels(), tex.wrap, interpolate(self.uv, self.faces, tri, bary))
        has_uv = self.has_uv[self.face_object[tri]]
        return np.where(has_uv[:, None], values, 1.0)

    def surface_colors(self, material: Material, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(K, 3) the colour c of the formula at the points: texel(uv) * base (docs/conventions.md
        section 10), the base interpolated."""
        colors = interpolate(self.colors, self.faces, tri, bary)
        texel = self.texels(material, tri, bary)
        return colors if texel is None else colors * texel

    def light(self, material: Material, points, normals, colors, planes=None) -> np.ndarray:
        scene = self.scene
        return phong_lighting(
            points,
            normals,
            colors,
            np.zeros(3),
            self.lights,
            material.ka,
            material.kd,
            material.ks,
            material.shininess,
            scene.ambient,
            view_dir=self.view_dir,
            two_sided=material.two_sided,
            planes=planes,
            shadows=self.shadow_maps,
        )


def _by_group(geom: SceneGeometry, tri: np.ndarray):
    """(material, indices into tri) for each material group with visible pixels."""
    group = geom.object_group[geom.face_object[tri]]
    if len(geom.groups) == 1:
        yield geom.groups[0][0], slice(None)
        return
    order = np.argsort(group, kind="stable")
    bounds = np.searchsorted(group[order], np.arange(len(geom.groups) + 1))
    for g, (material, _) in enumerate(geom.groups):
        if bounds[g + 1] > bounds[g]:
            yield material, order[bounds[g] : bounds[g + 1]]


def shade_phong(geom: SceneGeometry, tri, bary) -> np.ndarray:
    """Position, normal and colour interpolated, lit per fragment (normal renormalised); the
    colour is texel(uv) * base."""
    out = np.empty((len(tri), 3))
    for material, idx in _by_group(geom, tri):
        t, b = tri[idx], bary[idx]
        out[idx] = geom.light(
            material,
            interpolate(geom.points, geom.faces, t, b),
            interpolate(geom.normals, geom.faces, t, b),
            geom.surface_colors(material, t, b),
            geom.face_planes(t) if material.two_sided else None,
        )
    return out


def shade_flat(geom: SceneGeometry, tri, bary) -> np.ndarray:
    """The face's geometric normal, lit at the fragment's own position and colour."""
    out = np.empty((len(tri), 3))
    for material, idx in _by_group(geom, tri):
        t, b = tri[idx], bary[idx]
        normals = geom.flat_normals(t)
        out[idx] = geom.light(
            material,
            interpolate(geom.points, geom.faces, t, b),
            normals,
            geom.surface_colors(material, t, b),
            normals if material.two_sided else None,
        )
    return out


def light_vertices(geom: SceneGeometry, tri) -> np.ndarray:
    """(V, 3) colour lit at each vertex that a triangle in `tri` uses (others left 0), with
    the base colour and the per-vertex two-sided rule."""
    # Masks, not np.unique: no sort of the ~3 indices per visible pixel.
    visible = np.zeros(len(geom.faces), bool)
    visible[tri] = True
    used = np.zeros(len(geom.points), bool)
    used[geom.faces[visible]] = True
    vertex_group = np.zeros(len(geom.points), np.int64)
    vertex_group[geom.faces.ravel()] = np.repeat(geom.object_group[geom.face_object], 3)
    lit = np.zeros((len(geom.points), 3))
    for g, (material, _) in enumerate(geom.groups):
        idx = np.flatnonzero(used & (vertex_group == g)) if len(geom.groups) > 1 else np.flatnonzero(used)
        if len(idx):
            lit[idx] = geom.light(material, geom.points[idx], geom.normals[idx], geom.colors[idx])
    return lit


def shade_gouraud(geom: SceneGeometry, tri, bary, lit) -> np.ndarray:
    """Colour lit at the vertices, interpolated, times the texel (modulate). lit: (V, 3) from
    `light_vertices`, once per frame for all the visible triangles."""
    out = interpolate(lit, geom.faces, tri, bary)
    for material, idx in _by_group(geom, tri):
        if material.texture is not None:
            out[idx] *= geom.texels(material, tri[idx], bary[idx])
    return out


def shading_normals(geom: SceneGeometry, shading: str, tri, bary) -> np.ndarray:
    """(K, 3) the unit world normals that lighting used at the points (the normal channel):
    the renormalised interpolated normal (Phong), the geometric normal (flat), the per-vertex
    normals each vertex was lit with, interpolated and renormalised (Gouraud); turned towards
    the eye for a two-sided material by the same rule as the lighting."""
    out = np.empty((len(tri), 3))
    for material, idx in _by_group(geom, tri):
        t, b = tri[idx], bary[idx]
        if shading == "gouraud":
            corners = geom.faces[t].ravel()  # (3K,) the corners' vertices
            n = geom.normals[corners]
            if material.two_sided:
                n = facing_normals(n, _view(geom, geom.points[corners]))
            n = np.einsum("kj,kjc->kc", b, n.reshape(-1, 3, 3))
        else:
            n = geom.flat_normals(t) if shading == "flat" else interpolate(geom.normals, geom.faces, t, b)
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        if material.two_sided and shading != "gouraud":
            view = _view(geom, interpolate(geom.points, geom.faces, t, b))
            n = facing_normals(n, view, geom.face_planes(t))
        out[idx] = n
    return out


def _view(geom: SceneGeometry, points: np.ndarray) -> np.ndarray:
    """(K, 3) unit vectors from the (eye-relative) points to the eye, or the orthographic V."""
    if geom.view_dir is not None:
        return np.broadcast_to(geom.view_dir, points.shape)
    return -points / np.maximum(np.linalg.norm(points, axis=1, keepdims=True), 1e-300)
