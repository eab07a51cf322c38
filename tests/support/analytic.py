"""Analytic references: the lighting formula, and a sphere ray-cast through each pixel centre.

Geometry here is exact (no triangles), so it measures how well a renderer's triangulated,
interpolated picture approaches the true one. The formula is written out here from
docs/conventions.md section 1, not imported from glphong: a reference that called the code
under test could not see a mistake made there (and in the GLSL twin) at once.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

import glphong


def phong_reference(
    points, normals, colors, eye, lights, ka: float, kd: float, ks: float, shininess: float, ambient
) -> np.ndarray:
    """The formula of docs/conventions.md section 1, per colour channel, (P, 3) float64:

        I = clamp(c * (ka*Ia + sum_i Ii * (kd*max(N.Li, 0) + ks*S_i)), 0, 1)
        S_i = max(Ri.V, 0)^n where N.Li > 0, else 0;   Ri = 2 (N.Li) N - Li

    points, normals (made unit here), colors: (P, 3); eye: (3,); lights: objects with
    `intensity` and either `position` (a point light, Li towards it, its intensity divided by
    c + l d + q d^2 for an `attenuation` (c, l, q)) or `direction` (a directional light, the
    light travelling along it: Li = -direction), docs/conventions.md section 9; ambient: (3,) Ia.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    n_unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    to_eye = np.asarray(eye, dtype=np.float64) - p
    v = to_eye / np.linalg.norm(to_eye, axis=1, keepdims=True)
    colour = np.asarray(colors, dtype=np.float64).reshape(-1, 3)
    light_sum = np.zeros_like(p)
    for light in lights:
        if hasattr(light, "direction"):
            travel = np.asarray(light.direction, dtype=np.float64)
            l_unit = np.broadcast_to(-travel / np.linalg.norm(travel), p.shape)
            falloff = np.ones(len(p))
        else:
            to_light = np.asarray(light.position, dtype=np.float64) - p
            d = np.linalg.norm(to_light, axis=1)
            l_unit = to_light / d[:, None]
            c, lin, q = getattr(light, "attenuation", (1.0, 0.0, 0.0))
            falloff = 1.0 / (c + lin * d + q * d * d)
        n_l = (n_unit * l_unit).sum(axis=1)
        r = 2.0 * n_l[:, None] * n_unit - l_unit
        r_v = np.clip((r * v).sum(axis=1), 0.0, None)
        lit = n_l > 0
        spec = np.zeros_like(n_l)
        spec[lit] = r_v[lit] ** shininess  # NumPy's 0.0 ** 0 is 1, as the formula's 0^0
        weight = kd * np.clip(n_l, 0.0, None) + ks * spec
        light_sum += (weight * falloff)[:, None] * np.asarray(light.intensity, dtype=np.float64)
    total = ka * np.asarray(ambient, dtype=np.float64) + light_sum
    return np.clip(colour * total, 0.0, 1.0)


def icosphere_mesh(subdivisions: int, radius: float = 1.0, centre=(0.0, 0.0, 0.0)) -> glphong.Mesh:
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    verts = np.asarray(m.vertices) + np.asarray(centre)
    # Exact sphere normals at the vertices, as the analytic surface has.
    normals = (np.asarray(m.vertices)) / radius
    return glphong.Mesh(verts, np.asarray(m.faces), normals=normals)


def uv_sphere_mesh(subdivisions: int, repeat: float = 1.0) -> glphong.Mesh:
    """`icosphere_mesh` (unit, at the origin) with spherical uv: u round the y axis, v from the
    bottom pole to the top one, each `repeat` times over."""
    base = icosphere_mesh(subdivisions)
    v = np.asarray(base.vertices)
    uv = np.stack(
        [
            0.5 + np.arctan2(v[:, 0], v[:, 2]) / (2 * np.pi) * 0.999,
            0.5 + np.arcsin(np.clip(v[:, 1], -1, 1)) / np.pi,
        ],
        1,
    )
    return glphong.Mesh(v, base.faces, uv=uv * repeat)


def raycast_sphere(scene: glphong.Scene, centre, radius: float):
    """(image (H, W, 3) float64, hit mask (H, W)) of the true sphere under `scene`'s camera,
    lights and material; pixels sampled at their centres (docs/conventions.md section 4)."""
    cam = scene.camera
    h, w = cam.height, cam.width
    sy = 1.0 / math.tan(math.radians(cam.fov_y) / 2)
    sx = sy / cam.aspect if cam.fov_x is None else 1.0 / math.tan(math.radians(cam.fov_x) / 2)
    j, i = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    x_ndc = j / w * 2 - 1
    y_ndc = 1 - i / h * 2
    view = cam.view_matrix()
    rot = view[:3, :3]
    d_cam = np.stack([x_ndc / sx, y_ndc / sy, -np.ones_like(x_ndc)], -1)
    d = d_cam @ rot  # rot.T @ d for each pixel
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.asarray(cam.eye) - np.asarray(centre)
    b = d @ o
    c = o @ o - radius**2
    disc = b * b - c
    hit = disc >= 0
    t = -b - np.sqrt(np.where(hit, disc, 0))
    points = np.asarray(cam.eye) + t[..., None] * d
    normals = (points - np.asarray(centre)) / radius
    mat = scene.material
    colors = np.broadcast_to(mat.color, points.shape)
    lit = phong_reference(
        points.reshape(-1, 3),
        normals.reshape(-1, 3),
        colors.reshape(-1, 3),
        cam.eye,
        scene.lights,
        mat.ka,
        mat.kd,
        mat.ks,
        mat.shininess,
        scene.ambient,
    ).reshape(h, w, 3)
    image = np.where(hit[..., None], lit, np.asarray(scene.background))
    return image, hit


def sphere_scene(
    subdivisions: int,
    *,
    shininess: float = 32.0,
    width: int = 256,
    height: int = 256,
    ks: float = 0.5,
    lights=None,
) -> glphong.Scene:
    mesh = icosphere_mesh(subdivisions)
    cam = glphong.Camera((0.4, 0.3, 3.2), (0, 0, 0), (0, 1, 0), fov_y=45, width=width, height=height)
    if lights is None:
        lights = (
            glphong.PointLight((2.5, 2.0, 3.0), (0.9, 0.85, 0.8)),
            glphong.PointLight((-3.0, 0.5, 1.0), (0.2, 0.25, 0.4)),
        )
    mat = glphong.Material(ka=0.2, kd=0.7, ks=ks, shininess=shininess, color=(0.85, 0.6, 0.4))
    return glphong.Scene(mesh, cam, lights, mat, ambient=(0.3, 0.3, 0.3), background=(0, 0, 0))
