"""The Phong reflection model in NumPy: the oracle's twin of ``shaders/lighting.glsl``.

Formula (docs/conventions.md sections 1, 9; after the seed report, with its defects fixed),
per colour channel::

    I = clamp(c * (ka*Ia + sum_i Ii * (kd*max(N.Li, 0) + ks*S_i)), 0, 1)
    S_i = max(Ri.V, 0)^n if N.Li > 0 else 0,   Ri = 2 (N.Li) N - Li

with Ii divided by ``c + l d + q d^2`` for a point or spot light with attenuation (c, l, q)
at distance d (and by ``clamp(1 - (d / range)^4, 0, 1)`` where it has a range), a spot
light's terms scaled by its cone's `spot_factor` (section 13), and
Li = -direction for a directional light. Two-sided materials flip N towards
the eye where the eye is behind the triangle's plane (the plane's side being the one N points
to); per vertex, where there is no triangle, the plane is perpendicular to N itself (the GLSL
include says the same). The GLSL include and this function are the only two places the
formula lives; the tests hold them together.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)


def spot_factor(light, to_light: np.ndarray) -> np.ndarray:
    """(P,) the spot cone's scale of the terms (docs/conventions.md section 13, glTF
    KHR_lights_punctual's falloff): ``clamp((cos t - cos outer) / (cos inner - cos outer), 0, 1)^2``
    with ``cos t = dot(direction, -L)``. light: a `glphong.SpotLight` (unit `direction`,
    `inner_cone`, `outer_cone` in degrees); to_light: (P, 3) unit vectors towards it."""
    cos_outer = np.cos(np.radians(float(light.outer_cone)))
    cos_inner = np.cos(np.radians(float(light.inner_cone)))
    axis = _unit(np.asarray(light.direction, dtype=np.float64))
    cos_t = -(to_light @ axis)
    return np.clip((cos_t - cos_outer) / (cos_inner - cos_outer), 0.0, 1.0) ** 2


def facing_normals(normals: np.ndarray, view: np.ndarray, planes: np.ndarray | None = None) -> np.ndarray:
    """Unit normals (P, 3) flipped towards the eye where the eye is behind the plane (two-sided
    materials). normals: (P, 3) unit; view: (P, 3) or (3,) unit vectors to the eye; planes:
    optional (P, 3) normals of the triangles' planes (any length or sign), None meaning the
    plane perpendicular to each normal (the per-vertex rule)."""
    planes = normals if planes is None else planes
    view = np.broadcast_to(view, normals.shape)
    behind = (np.einsum("ij,ij->i", planes, normals) * np.einsum("ij,ij->i", planes, view)) < 0
    return np.where(behind[:, None], -normals, normals)


def phong_lighting(
    points: np.ndarray,
    normals: np.ndarray,
    colors: np.ndarray,
    eye,
    lights: Sequence,
    ka: float,
    kd: float,
    ks: float | np.ndarray,
    shininess: float | np.ndarray,
    ambient,
    *,
    view_dir=None,
    two_sided: bool = False,
    planes: np.ndarray | None = None,
    shadows=None,
) -> np.ndarray:
    """Lit colour at each point, (P, 3) float64 in [0, 1].

    points: (P, 3) positions of the points lit; normals: (P, 3) normals (renormalised here);
    colors: (P, 3) surface colours; eye: (3,) camera position, in the same frame as the
    points; lights: `glphong.PointLight`s (or anything with `position`, `intensity` and
    optionally `attenuation`), `glphong.SpotLight`s (a point light's and `direction`,
    `inner_cone`, `outer_cone`) and `glphong.DirectionalLight`s (`direction`, `intensity`), in
    that frame too; ka, kd, ks, shininess: the material (ks and shininess may be (P,) arrays,
    their values at each point: a specular or shininess map, section 14); ambient: (3,) RGB
    ambient intensity.
    view_dir: for an orthographic camera, the unit vector from the target towards the eye,
    used as V at every point (docs/conventions.md section 4). two_sided, planes: see
    `facing_normals` (planes only matter when two_sided). shadows: optional {index into
    `lights`: map} of shadowed lights, each map's ``visibility(points, normals, to_light)``
    (0 in shadow, 1 lit) scaling that light's terms (docs/conventions.md section 13).
    """
    points = np.asarray(points, dtype=np.float64)
    n = _unit(np.asarray(normals, dtype=np.float64))
    if view_dir is not None:
        view = np.broadcast_to(_unit(np.asarray(view_dir, dtype=np.float64)), points.shape)
    else:
        view = _unit(np.asarray(eye, dtype=np.float64) - points)
    if two_sided:
        n = facing_normals(n, view, planes)
    total = np.broadcast_to(ka * np.asarray(ambient, dtype=np.float64), points.shape).copy()
    for k, light in enumerate(lights):  # a handful of lights; each step is vectorised over all points
        direction = getattr(light, "direction", None)
        if direction is not None and getattr(light, "position", None) is None:
            to_light = np.broadcast_to(-_unit(np.asarray(direction, dtype=np.float64)), points.shape)
            falloff = None
        else:
            offset = np.asarray(light.position, dtype=np.float64) - points
            d = np.linalg.norm(offset, axis=1)
            to_light = offset / np.where(d > 0, d, 1.0)[:, None]
            c, lin, q = np.asarray(getattr(light, "attenuation", (1.0, 0.0, 0.0)), dtype=np.float64)
            falloff = None if (lin == 0 and q == 0 and c == 1) else 1.0 / (c + (lin + q * d) * d)
            reach = getattr(light, "range", None)
            if reach is not None:  # glTF's window (docs/conventions.md section 13)
                window = np.clip(1.0 - (d / reach) ** 4, 0.0, 1.0)
                falloff = window if falloff is None else falloff * window
        n_dot_l = np.einsum("ij,ij->i", n, to_light)
        diffuse = kd * np.maximum(n_dot_l, 0.0)
        reflected = 2.0 * n_dot_l[:, None] * n - to_light
        r_dot_v = np.maximum(np.einsum("ij,ij->i", reflected, view), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            # 0^0 is 1 here, as in GLSL's pow for n = 0 with a lit point.
            specular = np.where(n_dot_l > 0.0, ks * np.power(r_dot_v, shininess), 0.0)
        term = diffuse + specular
        if falloff is not None:
            term = term * falloff
        if hasattr(light, "outer_cone"):
            term = term * spot_factor(light, to_light)
        if shadows and k in shadows:
            term = term * shadows[k].visibility(points, n, to_light)
        total += term[:, None] * np.asarray(light.intensity, dtype=np.float64)
    return np.clip(np.asarray(colors, dtype=np.float64) * total, 0.0, 1.0)
