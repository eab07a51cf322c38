"""Fragment stages of the CPU oracle: attribute interpolation and shading (docs/conventions.md
sections 1, 2, 9, 10).

Deferred: these run once per visible pixel, after the depth resolve. Lighting is
`glphong.lighting.phong_lighting`, the one NumPy copy of the formula. Positions are in world
axes relative to the eye (as on the GPU), in float64.
"""

from __future__ import annotations

import numpy as np

from ..lighting import facing_normals, phong_lighting
from ..normals import face_normals
from ..plan import FrameView, ObjectPlan
from ..scene import Material, Scene
from .shadow_maps import shadow_maps
from .texture import float_levels, sample_bilinear, sample_trilinear, texel_footprint


def interpolate(values: np.ndarray, faces: np.ndarray, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Per-vertex `values` (V, C) blended at K points: triangle `tri` (K,) of `faces` (F, 3)
    with corner weights `bary` (K, 3). Returns (K, C) float64."""
    return np.einsum("kj,kjc->kc", bary, np.asarray(values, dtype=np.float64)[faces[tri]])


class SceneGeometry:
    """Every object of a scene with its vertices in world axes relative to the eye, all
    objects concatenated (float64): points (V, 3), unit world normals (V, 3), base colours
    (V, 3), uv (V, 2; 0 where a mesh has none), faces (F, 3) into them, and per face its
    object index and whether it is drawn in flat mode (it has a normal). The camera side (the
    eye, the lights relative to it, the view-projection and its clip range) and the draw groups
    (one mesh with one material; materials compare by value) are the frame plan's
    (`glphong.plan`), the one the GPU renderer draws from: `groups` lists (material, object
    indices)."""

    def __init__(self, scene: Scene):
        # The frame's plan (glphong.plan), as the GPU renderer reads it: its eye, its lights
        # relative to the eye, its clip range and view-projection, its draw groups.
        plan = ObjectPlan(scene.objects)
        view = FrameView(plan, scene)
        self.plan, self.view = plan, view
        eye = view.eye
        points, normals, colors, uv, faces, face_object, flat_drawn, handed = [], [], [], [], [], [], [], []
        tangents = []
        start = 0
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
            tangent = np.zeros((len(mesh.vertices), 4))
            if obj.material.normal_texture is not None and mesh.tangents is not None:
                tangent[:, :3] = mesh.tangents[:, :3] @ m[:3, :3].T  # as the GPU interpolates it
                tangent[:, 3] = mesh.tangents[:, 3] * (1.0 if np.linalg.det(m[:3, :3]) > 0 else -1.0)
            tangents.append(tangent)
            faces.append(mesh.faces + start)
            face_object.append(np.full(len(mesh.faces), k, np.int64))
            drawn = has_normal.get(id(mesh))
            if drawn is None:
                drawn = has_normal[id(mesh)] = np.any(face_normals(mesh.vertices, mesh.faces) != 0, axis=1)
            flat_drawn.append(drawn)
            handed.append(1.0 if np.linalg.det(m[:3, :3]) > 0 else -1.0)
            start += len(mesh.vertices)
        self.scene = scene
        self.points = np.concatenate(points)
        self.normals = np.concatenate(normals)
        self.colors = np.concatenate(colors)
        self.uv = np.concatenate(uv)
        #: (V, 4) world tangents (+u, the model matrix times the mesh's, and the sign of +v) of
        #: the normal-mapped objects, else 0.
        self.tangents = np.concatenate(tangents)
        self.faces = np.concatenate(faces)
        self.face_object = np.concatenate(face_object)
        self.flat_drawn = np.concatenate(flat_drawn)
        self.handedness = np.array(handed)
        self.has_uv = np.array([o.mesh.uv is not None for o in scene.objects])
        # The plan's draw groups (one mesh with one material), lit one group at a time.
        self.groups = [(scene.objects[g.lead].material, [int(k) for k in g.members]) for g in plan.groups]
        self.object_group = np.zeros(len(scene.objects), np.int64)
        for g, (_, members) in enumerate(self.groups):
            self.object_group[members] = g
        self.lights = view.lights
        self.shadow_maps = shadow_maps(
            scene, self.points, self.faces, self.face_object, eye, view.world_lights
        )
        self.view_dir = view.view_dir
        self.view_projection = view.view_projection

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
        return self._sample(material.texture, tri, bary)

    def emission(self, material: Material, tri: np.ndarray, bary: np.ndarray) -> np.ndarray | None:
        """(K, 3) the emission E at the points (docs/conventions.md section 14: `emissive`
        times the emissive texture where the mesh has uv), or None where the material emits
        nothing."""
        if not material.emits:
            return None
        texel = self._sample(material.emissive_texture, tri, bary)
        return (
            np.broadcast_to(material.emissive, (len(tri), 3)) if texel is None else material.emissive * texel
        )

    def _sample(self, tex, tri: np.ndarray, bary: np.ndarray) -> np.ndarray | None:
        rgba = self.sample_rgba(tex, tri, bary)
        return None if rgba is None else rgba[:, :3]

    def sample_rgba(self, tex, tri: np.ndarray, bary: np.ndarray) -> np.ndarray | None:
        """(K, 4) texture `tex` (RGBA, alpha 1 where it has none) at the points, 1 where the
        mesh has no uv, or None without a texture: at the uv through the texture's
        `uv_transform`, bilinearly (section 10), or trilinearly from its mip pyramid at the
        level of the analytic derivatives of that uv (section 14)."""
        if tex is None:
            return None
        uv = tex.transform_uv(interpolate(self.uv, self.faces, tri, bary))
        if tex.mipmaps and len(tri):
            duv = self.uv_derivatives(tri, bary)
            if tex.transformed:  # the derivatives of the transformed uv
                duv = np.einsum("ij,kjl->kil", tex.uv_transform[:, :2], duv)
            rho = texel_footprint(duv, tex.width, tex.height)
            with np.errstate(divide="ignore"):
                values = sample_trilinear(float_levels(tex), tex.wrap, uv, np.log2(rho))
        else:
            values = sample_bilinear(tex.rgba(), tex.wrap, uv)
        has_uv = self.has_uv[self.face_object[tri]]
        return np.where(has_uv[:, None], values, 1.0)

    def uv_derivatives(self, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(K, 2, 2) d(u, v)/d(x, y) at the points, x and y in pixels: rows u and v, columns
        x and y. Analytic: the triangle's plane seen through the camera's projection, the uv
        linear on the plane (so clipping does not change it)."""
        cam = self.scene.camera
        corners = self.points[self.faces[tri]]  # (K, 3, 3)
        uvs = self.uv[self.faces[tri]]  # (K, 3, 2)
        p = np.einsum("kj,kjc->kc", bary, corners)
        m = self.view_projection
        clip = p @ m[:, :3].T + m[:, 3]
        w = clip[:, 3:4]
        ndc = clip[:, :2] / w
        ds_x = cam.width / 2 * (m[0, :3] - ndc[:, :1] * m[3, :3]) / w  # (K, 3) d(x pixels)/dp
        ds_y = -cam.height / 2 * (m[1, :3] - ndc[:, 1:] * m[3, :3]) / w
        e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
        ja = np.stack([np.einsum("kc,kc->k", ds_x, e1), np.einsum("kc,kc->k", ds_y, e1)], 1)  # ds/da
        jb = np.stack([np.einsum("kc,kc->k", ds_x, e2), np.einsum("kc,kc->k", ds_y, e2)], 1)  # ds/db
        det = ja[:, 0] * jb[:, 1] - jb[:, 0] * ja[:, 1]
        det = np.where(np.abs(det) > 1e-300, det, 1e-300)
        # d(a, b)/d(x, y): the inverse of [[ds_x/da, ds_x/db], [ds_y/da, ds_y/db]].
        da = np.stack([jb[:, 1], -jb[:, 0]], 1) / det[:, None]
        db = np.stack([-ja[:, 1], ja[:, 0]], 1) / det[:, None]
        du1, du2 = uvs[:, 1] - uvs[:, 0], uvs[:, 2] - uvs[:, 0]  # (K, 2) d(u, v)/da, /db
        return du1[:, :, None] * da[:, None, :] + du2[:, :, None] * db[:, None, :]

    def _mapped(self, material: Material, tri: np.ndarray) -> np.ndarray:
        """(K,) whether the points' normals are bent by the material's normal map (it has
        one, and the point's mesh has uv)."""
        if material.normal_texture is None:
            return np.zeros(len(tri), bool)
        return self.has_uv[self.face_object[tri]]

    def fragment_normals(self, material: Material, tri: np.ndarray, bary: np.ndarray, normals: np.ndarray):
        """(K, 3) the normals Phong shading lights with: `normals` (interpolated), bent by the
        normal map filtered at the points (section 14) where the material has one."""
        mapped = self._mapped(material, tri)
        if not mapped.any():
            return normals
        texel = self.sample_rgba(material.normal_texture, tri, bary)
        assert texel is not None
        tangent = interpolate(self.tangents, self.faces, tri, bary)
        tangent[:, 3] = np.where(tangent[:, 3] < 0, -1.0, 1.0)
        bent = normal_in_frame(texel[:, :3], normals, tangent, material.normal_scale)
        return np.where(mapped[:, None], bent, normals)

    def face_normals_mapped(self, material: Material, tri: np.ndarray, normals: np.ndarray):
        """(K, 3) flat shading's normals: the faces' `normals` bent by the map's level 0 at
        the face's centre uv, in the face's own +u, +v frame (as flat.geom)."""
        mapped = self._mapped(material, tri)
        if not mapped.any():
            return normals
        from ..normals import face_tangents

        t, b = face_tangents(self.points, self.faces[tri], self.uv)
        unit = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        w = np.where(np.einsum("ij,ij->i", np.cross(unit, t), b) < 0, -1.0, 1.0)
        centre = self.uv[self.faces[tri]].mean(axis=1)
        tex = material.normal_texture
        assert tex is not None
        texel = sample_bilinear(tex.rgba(), tex.wrap, tex.transform_uv(centre))[:, :3]
        bent = normal_in_frame(texel, unit, np.concatenate([t, w[:, None]], axis=1), material.normal_scale)
        has_frame = np.linalg.norm(t, axis=1) > 0
        return np.where((mapped & has_frame)[:, None], bent, normals)

    def vertex_normals_mapped(self, material: Material, idx: np.ndarray, object_of: np.ndarray) -> np.ndarray:
        """(len(idx), 3) Gouraud's normals at vertices `idx` (of objects `object_of`): bent by
        the map's level 0 at the vertex's uv where the material has one."""
        normals = self.normals[idx]
        tex = material.normal_texture
        mapped = self.has_uv[object_of] if tex is not None else np.zeros(len(idx), bool)
        if tex is None or not mapped.any():
            return normals
        texel = sample_bilinear(tex.rgba(), tex.wrap, tex.transform_uv(self.uv[idx]))[:, :3]
        tangent = self.tangents[idx].copy()
        bent = normal_in_frame(texel, normals, tangent, material.normal_scale)
        return np.where(mapped[:, None], bent, normals)

    def specular_maps(self, material: Material, tri: np.ndarray, bary: np.ndarray) -> dict:
        """{"ks": (K,), "shininess": (K,)} at the points where the material has a specular or a
        shininess map (section 14: ks, or n, times the mean of the texel's RGB), filtered like
        the colour texture (1 where the mesh has no uv); the keys it has no map for absent."""
        out = {}
        for key, tex in (("ks", material.specular_texture), ("shininess", material.shininess_texture)):
            texel = self._sample(tex, tri, bary)
            if texel is not None:
                out[key] = getattr(material, key) * texel.mean(axis=1)
        return out

    def vertex_specular_maps(self, material: Material, idx: np.ndarray, object_of: np.ndarray) -> dict:
        """`specular_maps` at vertices `idx` (of objects `object_of`), for Gouraud: each map's
        level 0 at the vertex's uv (as the normal map's)."""
        out = {}
        for key, tex in (("ks", material.specular_texture), ("shininess", material.shininess_texture)):
            if tex is not None:
                texel = sample_bilinear(tex.rgba(), tex.wrap, tex.transform_uv(self.uv[idx]))[:, :3]
                mean = np.where(self.has_uv[object_of], texel.mean(axis=1), 1.0)
                out[key] = getattr(material, key) * mean
        return out

    def surface_colors(self, material: Material, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(K, 3) the colour c of the formula at the points: texel(uv) * base (docs/conventions.md
        section 10), the base interpolated."""
        colors = interpolate(self.colors, self.faces, tri, bary)
        texel = self.texels(material, tri, bary)
        return colors if texel is None else colors * texel

    def light(self, material: Material, points, normals, colors, planes=None, maps=None) -> np.ndarray:
        """The formula at the points with the material's values, ks and shininess replaced by
        those of `maps` (`specular_maps`) where it has them."""
        scene = self.scene
        maps = maps or {}
        return phong_lighting(
            points,
            normals,
            colors,
            np.zeros(3),
            self.lights,
            material.ka,
            material.kd,
            maps.get("ks", material.ks),
            maps.get("shininess", material.shininess),
            scene.ambient,
            view_dir=self.view_dir,
            two_sided=material.two_sided,
            planes=planes,
            shadows=self.shadow_maps,
        )


def normal_in_frame(texel: np.ndarray, normals: np.ndarray, tangents: np.ndarray, scale: float) -> np.ndarray:
    """(K, 3) the tangent-space normals 2 texel - 1 (x and y times `scale`) in the frames of
    `normals` (K, 3) and `tangents` (K, 4: +u, made perpendicular to the normal, and the sign
    of +v against cross(N, T)): normalize(T n.x + B n.y + N n.z), B = w cross(N, T)."""
    n_t = texel * 2.0 - 1.0
    n_t[:, :2] *= scale
    n = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    t = tangents[:, :3] - n * np.einsum("ij,ij->i", n, tangents[:, :3])[:, None]
    length = np.linalg.norm(t, axis=1, keepdims=True)
    t = t / np.maximum(length, 1e-300)
    b = tangents[:, 3:4] * np.cross(n, t)
    bent = t * n_t[:, :1] + b * n_t[:, 1:2] + n * n_t[:, 2:3]
    bent /= np.maximum(np.linalg.norm(bent, axis=1, keepdims=True), 1e-300)
    return np.where(length > 0, bent, n)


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
            geom.fragment_normals(material, t, b, interpolate(geom.normals, geom.faces, t, b)),
            geom.surface_colors(material, t, b),
            geom.face_planes(t) if material.two_sided else None,
            geom.specular_maps(material, t, b),
        )
        _emit(geom, material, out, idx, t, b)
    return out


def _emit(geom: SceneGeometry, material: Material, out: np.ndarray, idx, tri, bary) -> None:
    """Add the material's emission to the lit colours out[idx], clamped (docs/conventions.md
    section 14: I = clamp(c * I_lit + E, 0, 1))."""
    emission = geom.emission(material, tri, bary)
    if emission is not None:
        out[idx] = np.minimum(np.clip(out[idx], 0.0, 1.0) + emission, 1.0)


def shade_flat(geom: SceneGeometry, tri, bary) -> np.ndarray:
    """The face's geometric normal, lit at the fragment's own position and colour."""
    out = np.empty((len(tri), 3))
    for material, idx in _by_group(geom, tri):
        t, b = tri[idx], bary[idx]
        normals = geom.face_normals_mapped(material, t, geom.flat_normals(t))
        out[idx] = geom.light(
            material,
            interpolate(geom.points, geom.faces, t, b),
            normals,
            geom.surface_colors(material, t, b),
            geom.flat_normals(t) if material.two_sided else None,
            geom.specular_maps(material, t, b),
        )
        _emit(geom, material, out, idx, t, b)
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
    vertex_object = np.zeros(len(geom.points), np.int64)
    vertex_object[geom.faces.ravel()] = np.repeat(geom.face_object, 3)
    lit = np.zeros((len(geom.points), 3))
    for g, (material, _) in enumerate(geom.groups):
        idx = np.flatnonzero(used & (vertex_group == g)) if len(geom.groups) > 1 else np.flatnonzero(used)
        if len(idx):
            normals = geom.vertex_normals_mapped(material, idx, vertex_object[idx])
            maps = geom.vertex_specular_maps(material, idx, vertex_object[idx])
            lit[idx] = geom.light(material, geom.points[idx], normals, geom.colors[idx], maps=maps)
    return lit


def shade_gouraud(geom: SceneGeometry, tri, bary, lit) -> np.ndarray:
    """Colour lit at the vertices, interpolated, times the texel (modulate). lit: (V, 3) from
    `light_vertices`, once per frame for all the visible triangles."""
    out = interpolate(lit, geom.faces, tri, bary)
    for material, idx in _by_group(geom, tri):
        if material.texture is not None:
            out[idx] *= geom.texels(material, tri[idx], bary[idx])
        _emit(geom, material, out, idx, tri[idx], bary[idx])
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
            n = geom.vertex_normals_mapped(material, corners, np.repeat(geom.face_object[t], 3))
            if material.two_sided:
                n = facing_normals(n, _view(geom, geom.points[corners]))
            n = np.einsum("kj,kjc->kc", b, n.reshape(-1, 3, 3))
        else:
            if shading == "flat":
                n = geom.face_normals_mapped(material, t, geom.flat_normals(t))
            else:
                n = geom.fragment_normals(material, t, b, interpolate(geom.normals, geom.faces, t, b))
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
